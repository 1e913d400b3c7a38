"""``EnvConfig.pd_gain_scale``: a per-robot factor on Table I's PD gains (beyond the paper, for Laikago)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch

from manyquad.envs import EnvConfig, ManyQuadrupedEnv
from manyquad.evaluation.open_loop import _grid_actions
from manyquad.policy.config import load_config, resolve_config_path
from manyquad.robots.usd_reader import read_robot_params, robot_usd_path
from manyquad.sim.groups import load_assets, scale_pd_gains


def test_scaling_multiplies_kp_and_keeps_the_damping_ratio():
    (asset,) = load_assets(["a1"]).values()
    scale = float(np.random.default_rng().uniform(0.3, 4.0))
    scaled = scale_pd_gains(asset, scale)
    before, after = asset.params.paper, scaled.params.paper
    assert after.kp == pytest.approx(before.kp * scale, rel=1e-12)
    # zeta = Kd / (2 sqrt(Kp m)) is unchanged for any load m.
    assert after.kd / math.sqrt(after.kp) == pytest.approx(before.kd / math.sqrt(before.kp), rel=1e-12)
    assert dataclasses.replace(after, kp=before.kp, kd=before.kd) == before  # nothing else moves
    assert scaled.builder is asset.builder and asset.params.paper == before  # the original asset is untouched


def test_the_env_gives_only_the_named_robot_stiffer_joints():
    scale = float(np.random.default_rng().uniform(1.5, 3.0))
    env = ManyQuadrupedEnv(
        EnvConfig(robots={"laikago": 2, "a1": 1, "dog1": 1}, pd_gain_scale={"laikago": scale}, use_graph=False)
    )
    checked = set()
    for runtime in env._runtimes:
        kp, kd = runtime.controller.kp.numpy(), runtime.controller.kd.numpy()
        for world, robot in enumerate(runtime.group.world_robot_np):
            name = runtime.group.robots[robot]
            file_gains = read_robot_params(robot_usd_path(name)).paper
            factor = scale if name == "laikago" else 1.0
            assert kp[world] == pytest.approx(file_gains.kp * factor, rel=1e-6), name
            assert kd[world] == pytest.approx(file_gains.kd * math.sqrt(factor), rel=1e-6), name
            checked.add(name)
    assert checked == {"laikago", "a1", "dog1"}


def _laikago_trot(gain_scale: dict[str, float]) -> tuple[float, int]:
    """Laikago's mean v_x [m/s] over 1-3 s under the constant command mu = 2.25, f = 5 Hz, trot-coupled, and its
    falls."""
    cfg = load_config(resolve_config_path("smooth")).env
    cfg = dataclasses.replace(cfg, robots={"laikago": 2}, pd_gain_scale=gain_scale, use_graph=False, device="cpu")
    env = ManyQuadrupedEnv(cfg)
    env.get_observations()
    action = _grid_actions([(0.0, 1.0)], torch.zeros(env.num_envs, dtype=torch.long), env.num_actions, False, "cpu")
    velocity, falls = [], 0
    with torch.inference_mode():
        for step in range(300):
            env.step(action)
            m = env.metrics()
            falls += int(m["fell"].sum())
            if step >= 100:
                velocity.append(m["forward_velocity"].mean().item())
    return float(np.mean(velocity)), falls


def test_doubled_gains_turn_laikagos_constant_trot_forward():
    """docs/results.md, "No policy": under Table I's gains every constant command walks Laikago backward; with Kp
    doubled (the smooth task's gains) this one walks it forward."""
    assert _laikago_trot({})[0] < 0.0
    velocity, falls = _laikago_trot({"laikago": 2.0})
    assert velocity > 0.5 and falls == 0


def test_the_smooth_config_scales_laikago_and_aliengo_only():
    cfg = load_config(resolve_config_path("smooth")).env
    assert cfg.pd_gain_scale == {"laikago": 2.0, "aliengo": 2.0}
    assert cfg.cpg.phase_coupling > 0.0  # on top of the coupled smooth CPG


@pytest.mark.parametrize(
    ("scale", "message"),
    [
        ({"laikgo": 2.0}, "pd_gain_scale: .*laikgo"),
        ({"laikago": 0.0}, r"pd_gain_scale\['laikago'\] must be a finite positive number, got 0.0"),
        ({"laikago": float("nan")}, r"pd_gain_scale\['laikago'\] must be a finite positive number"),
        ({"laikago": True}, r"pd_gain_scale\['laikago'\] must be a finite positive number, got True"),
        ({"laikago": "2"}, r"pd_gain_scale\['laikago'\] must be a finite positive number, got '2'"),
    ],
)
def test_bad_gain_scales_are_refused_by_name(scale, message):
    with pytest.raises(ValueError, match=message):
        EnvConfig(robots={"a1": 1}, pd_gain_scale=scale)


def test_the_loader_refuses_a_scale_for_a_robot_it_does_not_load():
    with pytest.raises(ValueError, match="gain scale names robots not in the mix: laikago"):
        load_assets(["a1"], gain_scale={"laikago": 2.0})
    (asset,) = load_assets(["a1"]).values()
    with pytest.raises(ValueError, match=r"a1\.usda: PD gain scale must be finite and positive, got -1"):
        scale_pd_gains(asset, -1.0)


def test_the_native_mujoco_loop_takes_the_policys_gain_scale():
    """sim2sim runs a policy at the gains it was trained with (``sim2sim`` scales the asset it gives the loop)."""
    from manyquad.evaluation.native_mujoco import LoopSettings

    cfg = EnvConfig(robots={"a1": 1}, pd_gain_scale={"laikago": 2.0})
    assert LoopSettings.from_env_config(cfg).pd_gain_scale == {"laikago": 2.0}
    assert LoopSettings.from_env_config(EnvConfig(robots={"a1": 1})).pd_gain_scale == {}
