"""The CPG-RL control layer: the policy's action modulates one oscillator per leg (rhythm generator), pattern
formation maps each oscillator's state to a foot target, and analytic IK maps the targets to joint targets that a
joint PD tracks.

- :mod:`manyquad.control.constants`: the layer's constants, written once (``kernels/constants.py``) and shared by
  the Warp kernels and the numpy twin, plus the gaits' phase patterns and the action's sizes;
- :mod:`manyquad.control.config`: :class:`~manyquad.control.config.CpgConfig`, the options between the policy's
  commands and the oscillators (filters, frequency floor, phase coupling, swing lift);
- :mod:`manyquad.control.controller`: :class:`~manyquad.control.controller.CpgController`, which launches the Warp
  kernels (``manyquad.kernels``) for a batch of worlds;
- :mod:`manyquad.control.numpy_control`: the same layer in numpy for one robot, a line-by-line twin of the kernels
  (the deployment controller's and the robot checks' maths).

Below ``robots``, ``sim`` and everything else: this package imports only ``manyquad.kernels`` (and warp, numpy,
newton in the controller). Importing the package, its constants, config or numpy twin pulls in no warp.
"""
