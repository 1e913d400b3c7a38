"""A trained policy and what it needs wherever it runs: the run config it was trained with, its file, the env it
runs in, its export and its deployment.

- :mod:`manyquad.policy.config`: :class:`~manyquad.policy.config.TrainConfig`, a run's TOML config (env, PPO,
  networks, runner, :mod:`phases <manyquad.policy.phases>`), which every checkpoint carries;
- :mod:`manyquad.policy.policy_file`: read a checkpoint or a ``policies/*.pt`` file, rebuild its actor and the env
  config to evaluate it in;
- :mod:`manyquad.policy.env_factory`: which env class a run or an evaluation builds;
- :mod:`manyquad.policy.export`: the actor as ONNX (with the metadata the deployment reads) or as a small ``.pt``;
- :mod:`manyquad.policy.deploy`: the numpy deployment controller that runs the ONNX file on a robot;
- :mod:`manyquad.policy.tasks`: the named tasks, each with one config and one shipped policy, and the tasks table.

Training and evaluation both import this package; it imports neither. Importing the package, or its deployment
controller, pulls in no torch.
"""
