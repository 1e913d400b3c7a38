"""Helpers of the evaluation tests."""

from __future__ import annotations

import contextlib
import io

import numpy as np

from manyquad.cli import main


def run_cli(argv: list) -> str:
    """``manyquad ARGV`` in this process; its stdout."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        rc = main([str(a) for a in argv])
    assert rc == 0, out.getvalue()
    return out.getvalue()


def linear_policy(path, obs_dim: int, action_dim: int):
    """An ONNX policy ``obs`` (batch, obs_dim) -> ``actions`` (batch, action_dim) of zero weights, written to ``path``
    (its sizes are what a test needs)."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    weight = numpy_helper.from_array(np.zeros((obs_dim, action_dim), dtype=np.float32), name="w")
    graph = helper.make_graph(
        [helper.make_node("MatMul", ["obs", "w"], ["actions"])],
        "linear",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["batch", obs_dim])],
        [helper.make_tensor_value_info("actions", TensorProto.FLOAT, ["batch", action_dim])],
        initializer=[weight],
    )
    onnx.save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)]), path)
    return path
