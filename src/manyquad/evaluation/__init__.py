"""Evaluation of trained policies: reports and figures, USD recordings, the paper's experiments, ONNX export and a
numpy deployment controller. Heavy modules are imported by the commands that need them."""
