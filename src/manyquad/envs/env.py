"""``ManyQuadrupedEnv``: every robot of a mix in one vectorized env, behind rsl-rl's ``VecEnv``.

One control step (100 Hz) runs, for each topology group: a snapshot of the base and joints, the
CPG-RL control layer and SolverMuJoCo for ``substeps`` physics steps, the base's motion over the step, the
reward terms (``manyquad.envs.rewards``) and their sum, the termination terms, the reset of the done worlds (in
kernels, masked), the velocity commands' draws (with ``EnvConfig.commands``), and the observation. Each group's step is
captured as a graph after a warm-up step (a CUDA graph on the GPU, Warp's CPU replay on the CPU, or
eager); on the GPU the groups run concurrently, each on its own stream (``manyquad.sim.streams``),
and the env's streams are ordered with torch's by events (``manyquad.envs.torch_handoff``). The
env's buffers are Warp arrays that torch sees without a copy; rows are envs, grouped by topology
group, interleaving the robots inside a group.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import newton
import numpy as np
import torch
import warp as wp
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from manyquad.control.constants import MU_MIN
from manyquad.control.controller import CpgController
from manyquad.envs.config import EnvConfig, RewardConfig
from manyquad.envs.grid_terrain import GridSpawns, env_ground
from manyquad.envs.perturbation_draws import world_seed_key
from manyquad.envs.perturbations import perturb_model
from manyquad.envs.rewards import ALWAYS_LOGGED, TERM_NAMES, TermInputs, check_terms, reward_launches
from manyquad.envs.torch_handoff import TorchHandoff
from manyquad.kernels import env_step as k
from manyquad.kernels import perturbations as kp
from manyquad.kernels.action_layout import action_layout, rest_action
from manyquad.kernels.base_motion import MOTION_COLUMN, MOTION_DIM, measure_base_motion, snapshot_before_step
from manyquad.kernels.commands import COMMAND_DIM, resample_commands
from manyquad.kernels.observation import (
    ObservationModel,
    layout_slice,
    obs_offsets,
    observation_layout,
    write_observation,
)
from manyquad.kernels.reward_terms import sum_reward_terms
from manyquad.kernels.structs import filled
from manyquad.kernels.termination import TerminationModel, evaluate_termination
from manyquad.robots.usd_reader import robot_stem
from manyquad.sim.groups import RobotGroup, SimConfig, build_groups
from manyquad.sim.stepping import GroupStepper
from manyquad.sim.streams import GroupStreams

MESH_CAPACITY = {"nconmax": 160, "njmax": 640}
"""Per-world contact and constraint-row capacities on a mesh ground (``TerrainGridConfig.ground = "mesh"``): Newton's
pipeline reports every shape pair within its contact gap, on the CPU about 107 contacts per standing world against
the 48 that MuJoCo's own contacts fit in (``SimConfig``'s defaults), so they would overflow and be dropped."""

FOOT_CONTACT_HEIGHT = 0.005
"""A foot touches the ground when its sphere's lowest point is within this height of it [m]."""

STATS = ("forward_velocity", *(f"reward_{name}" for name in ALWAYS_LOGGED), "fall_rate", "episode_length")
"""Per-robot statistics in ``extras["log"]`` as ``/robot/<name>/<stat>`` in every env: the forward velocity, the
reward terms declared ``logged="always"`` (``manyquad.envs.rewards``), the fall rate and the episode length; an env
also logs its other active reward terms (``reward_<term>``) and, with commands, ``lin_vel_error`` [m/s] and
``yaw_rate_error`` [rad/s] (:attr:`ManyQuadrupedEnv.stat_names`)."""

check_terms()  # every declared reward term has its kernel, taking its declared inputs


def world_seed_keys(group: RobotGroup) -> np.ndarray:
    """Per world of ``group``, an int32 key into the reset's random numbers made from the robot's name and the
    world's index among that robot's worlds only, so that a robot's initial conditions are the same whichever
    robots share the batch (the k-th env of Spot draws the same numbers alone and among all 16). A robot file is
    keyed by its file's stem, not its path, so that it draws the same wherever it lies (a copy of ``a1.usda`` as
    the library's A1)."""
    index = np.zeros(group.world_count, dtype=np.int64)
    seen: dict[int, int] = {}
    for w, r in enumerate(group.world_robot_np):
        index[w] = seen.get(int(r), 0)
        seen[int(r)] = index[w] + 1
    stems = [robot_stem(name) for name in group.robots]
    keys = [world_seed_key(stems[r], int(i)) for r, i in zip(group.world_robot_np, index, strict=True)]
    return np.array(keys, dtype=np.int32)


@dataclass
class _GroupRuntime:
    """One group's simulation, controller and its rows in the env's buffers."""

    group: RobotGroup
    controller: CpgController
    stepper: GroupStepper
    rows: slice
    nominal_height: wp.array
    nominal_q: wp.array
    foot_radius: wp.array
    base_pose: wp.array
    """(worlds,) vec3: the base's (x, y, yaw) at the start of the control step."""
    joint_qd_prev: wp.array
    rpy_at_reset: wp.array
    seed_key: wp.array
    """(worlds,) the world's key into the reset's random numbers (:func:`world_seed_keys`)."""
    time_out_length: wp.array
    """(worlds,) control steps after which the current episode times out."""
    world_mask: wp.array
    """(worlds + 1,) bool: worlds reset this step (the last entry, Newton's global world, stays False)."""
    foot_contact: wp.array
    yaw_since_reset: wp.array
    """(worlds,) the yaw turned since reset, written by :meth:`ManyQuadrupedEnv.metrics`."""
    command_steps_left: wp.array
    """(worlds,) control steps until the next command draw."""
    reward_inputs: TermInputs
    """The arrays the group's reward terms read."""
    reward_launches: list
    """(kernel, inputs) of the group's active reward terms (``manyquad.envs.rewards.reward_launches``)."""
    termination: TerminationModel
    """What the termination terms compare with (``nominal_height``, ``time_out_length``, the config's thresholds)."""
    reset_model: k.ResetModel
    """What the reset reads (the nominal pose, the seed keys, the config's ranges)."""
    observation_model: ObservationModel
    """What the observation reads besides the state (offsets, feet, ground)."""
    perturbation_model: kp.PerturbationModel
    """What the perturbations' draws read (the seed, the seed keys, the config's ranges)."""


class ManyQuadrupedEnv(VecEnv):
    """The vectorized multi-robot env (rsl-rl 5.5 ``VecEnv``)."""

    def __init__(self, cfg: EnvConfig | None = None):
        self.cfg = cfg = cfg or EnvConfig()
        wp.init()
        self.wp_device = wp.get_device(cfg.device)
        self.device = str(self.wp_device) if not self.wp_device.is_cpu else "cpu"
        mesh = cfg.terrain.kind == "grid" and cfg.terrain.grid.ground == "mesh"  # MuJoCo collides a mesh's hull
        sim_config = SimConfig(
            physics_dt=cfg.physics_dt,
            control_mode="torque",
            ground_contact=cfg.ground_contact,
            newton_contacts=mesh,
            **(MESH_CAPACITY if mesh else {}),
        )
        ground, self.ground_grid, self.terrain_grid = env_ground(cfg.terrain, list(cfg.robots), cfg.robot_dirs)
        """The ground's heights for the kernels; on a grid terrain also its tiles (else None)."""
        self.groups = build_groups(
            cfg.robots,
            self.wp_device,
            sim_config,
            ground=ground,
            robot_dirs=cfg.robot_dirs,
            gain_scale={name: s for name, s in cfg.pd_gain_scale.items() if name in cfg.robots},
        )
        self._ground_heights = self.ground_grid.to_device(self.wp_device)
        self.num_envs = sum(g.world_count for g in self.groups)
        self.action_layout = action_layout(cfg.steering)
        """(name, size, rest) of the action's blocks (``kernels/action_layout.py``)."""
        self.num_actions = cfg.action_size
        self.max_episode_length = cfg.max_episode_length
        self.robot_names = [name for g in self.groups for name in g.robots]
        self.obs_layout = observation_layout(self.num_actions, cfg.observe_heading, cfg.commands.enabled)
        """(name, size) of the observation's blocks (``kernels/observation_layout.py``)."""
        self.obs_dim = cfg.observation_size
        self.actor_obs_dim = cfg.actor_observation_size
        """Entries of the actor's observation (``get_observations()["policy"]``)."""
        self._obs_offsets = obs_offsets(self.obs_layout)
        dropped = () if cfg.actor_observes_lin_vel else ("root_lin_vel_b",)
        self.actor_obs_layout = tuple(block for block in self.obs_layout if block[0] not in dropped)
        """(name, size) of the actor's observation blocks: :attr:`obs_layout` less the base's linear velocity
        without ``EnvConfig.actor_observes_lin_vel`` (the critic's is :attr:`obs_layout`)."""
        kept = [i for name, size in self.obs_layout if name not in dropped for i in range(*self._block_columns(name))]
        self._actor_columns = torch.as_tensor(kept, dtype=torch.long, device=self.device) if dropped else None

        self._make_buffers()
        env_robot = self._make_runtimes()
        self._make_torch_views(env_robot)
        self._grid_spawns: GridSpawns | None = None
        """The terrain curriculum's spawn points (a grid terrain only; elsewhere every env spawns at the origin)."""
        if self.terrain_grid is not None:
            self._grid_spawns = GridSpawns(
                self.terrain_grid,
                self.robot_names,
                self.env_robot,
                self._spawn_point_t,
                max_start_level=cfg.terrain.grid.max_start_level,
                seed=cfg.seed,
            )
            self._curriculum_velocity = torch.tensor([[cfg.v_max, 0.0]], device=self.device).expand(self.num_envs, 2)
            """What the curriculum takes as commanded without velocity commands: the forward tasks' v_max [m/s]."""
        extra_terms = [t for t in cfg.reward.active_terms if f"reward_{t}" not in STATS]
        self.stat_names: tuple[str, ...] = STATS + tuple(f"reward_{t}" for t in extra_terms)
        """The per-robot statistics this env logs (:data:`STATS`, then its other active terms and, with commands,
        the tracking errors)."""
        if cfg.commands.enabled:
            self.stat_names += ("lin_vel_error", "yaw_rate_error")

        self._streams = GroupStreams(self.wp_device, len(self._runtimes))
        self._handoff = TorchHandoff(self.wp_device, self._streams.main)
        self._graphs: list[wp.Graph | None] = [None] * len(self._runtimes)
        self._use_graph = cfg.use_graph and (self.wp_device.is_cpu or wp.is_mempool_enabled(self.wp_device))
        with self._handoff():
            for rt in self._runtimes:
                self._reset_and_observe(rt)
            self._done.zero_()

    # ------------------------------------------------------------------------------------------
    # Construction

    def _make_buffers(self) -> None:
        """The env's Warp buffers, one row per env (groups' rows in order), allocated once."""
        n, dev = self.num_envs, self.wp_device
        self._action = wp.zeros((n, self.num_actions), dtype=float, device=dev)  # applied, in [-1, 1]
        self._action_raw = wp.zeros((n, self.num_actions), dtype=float, device=dev)  # the policy's output
        self._action_prev = wp.zeros((n, self.num_actions), dtype=float, device=dev)  # as last observed
        rest = np.asarray(rest_action(self.action_layout), dtype=np.float32)
        self._action_rest: wp.array = wp.array(rest, dtype=float, device=dev)
        self._obs = wp.zeros((n, self.obs_dim), dtype=float, device=dev)
        self._reward = wp.zeros(n, dtype=float, device=dev)
        self._reward_terms = wp.zeros((n, len(TERM_NAMES)), dtype=float, device=dev)  # inactive columns stay 0
        self._done = wp.ones(n, dtype=int, device=dev)  # everything starts with a reset
        self._time_out = wp.zeros(n, dtype=int, device=dev)
        self._done_reason = wp.zeros(n, dtype=int, device=dev)
        self._motion = wp.zeros((n, MOTION_DIM), dtype=float, device=dev)
        self._command = wp.zeros((n, COMMAND_DIM), dtype=float, device=dev)  # stays 0 without commands
        self._command_hold = wp.zeros(1, dtype=int, device=dev)  # 1: set_command's commands, no draws
        self._episode_length = wp.zeros(n, dtype=int, device=dev)
        self._nan_count = wp.zeros(1, dtype=int, device=dev)
        self._rng_counter = wp.zeros(1, dtype=int, device=dev)
        self._spawn_point = wp.zeros(n, dtype=wp.vec3, device=dev)
        """(envs,) where a reset env starts: its base's x, y and the ground's z under it [m] (``ResetModel``)."""
        self._make_perturbation_buffers()

    def _make_perturbation_buffers(self) -> None:
        """The perturbations' buffers (``EnvConfig.perturbations``), one row per env; unused ones stay small."""
        n, dev, p = self.num_envs, self.wp_device, self.cfg.perturbations
        slots = p.action_latency_steps[1] + 1
        self._action_history = wp.zeros((n, slots, self.num_actions), dtype=float, device=dev)
        """(envs, latency + 1, actions) the ring of the last actions (``kernels/perturbations.py``)."""
        self._action_applied = (
            wp.zeros((n, self.num_actions), dtype=float, device=dev) if p.latency_on else self._action
        )
        """The action the CPG applies: the policy's of ``latency_steps`` steps ago (its own without a latency)."""
        self._latency_steps = wp.zeros(n, dtype=int, device=dev)
        """(envs,) each env's action latency [control steps], drawn at reset."""
        self._push_steps_left = wp.zeros(n, dtype=int, device=dev)
        """(envs,) control steps until each env's next push."""
        self._push_velocity = wp.zeros(n, dtype=wp.vec3, device=dev)
        """(envs,) the push of the last step, in the world frame [m/s] (zero without one)."""
        self._obs_noise_scale: wp.array = wp.array(p.noise_scale(self.obs_layout), dtype=float, device=dev)
        """(obs_dim,) the noise scale of each observation entry, in its units (``observation_noise``)."""
        self._obs_policy = wp.zeros((n, self.obs_dim), dtype=float, device=dev) if p.noise_on else self._obs
        """The actor's observation: the critic's (``_obs``) plus noise, or that same buffer without noise."""

    def _make_runtimes(self) -> list[np.ndarray]:
        """Each group's controller, stepper and rows in the buffers (:class:`_GroupRuntime`); returns each group's
        robot index per world, offset into :attr:`robot_names`."""
        self._runtimes: list[_GroupRuntime] = []
        offset = 0
        robot_offset = 0
        env_robot = []
        cfg = self.cfg
        for g in self.groups:
            rows = slice(offset, offset + g.world_count)
            perturb_model(g, cfg.perturbations, cfg.seed, world_seed_keys(g))
            controller = CpgController(
                g,
                cfg.physics_dt,
                action=self._action_applied[rows],
                velocity_feedforward=cfg.pd_velocity_feedforward,
                steering=cfg.steering,
                cpg=cfg.cpg,
                control_dt=cfg.control_dt,
                velocity_command=self._command[rows],
                frequency_max_hz=cfg.frequency_max_hz,
            )
            stepper = GroupStepper(
                g,
                cfg.substeps,
                cfg.physics_dt,
                before_substep=controller.substep,
                before_step=controller.begin_control_step,
                use_graph=False,  # the env captures each group's whole control step itself
            )
            self._runtimes.append(self._make_runtime(g, controller, stepper, rows))
            env_robot.append(g.world_robot_np + robot_offset)
            offset += g.world_count
            robot_offset += len(g.robots)
        return env_robot

    def _make_torch_views(self, env_robot: list[np.ndarray]) -> None:
        """Torch tensors of the Warp buffers (zero-copy), and the robot of each env."""
        self._obs_t = wp.to_torch(self._obs)
        self._obs_policy_t = wp.to_torch(self._obs_policy)
        self._action_applied_t = wp.to_torch(self._action_applied)
        self._push_velocity_t = wp.to_torch(self._push_velocity)
        self._latency_steps_t = wp.to_torch(self._latency_steps)
        self._action_t = wp.to_torch(self._action)
        self._action_raw_t = wp.to_torch(self._action_raw)
        self._reward_t = wp.to_torch(self._reward)
        self._reward_terms_t = wp.to_torch(self._reward_terms)
        self._done_t = wp.to_torch(self._done)
        self._time_out_t = wp.to_torch(self._time_out)
        self._motion_t = wp.to_torch(self._motion)
        self._command_t = wp.to_torch(self._command)
        self._episode_length_t = wp.to_torch(self._episode_length)
        self._nan_count_t = wp.to_torch(self._nan_count)
        self._spawn_point_t = wp.to_torch(self._spawn_point)
        self._base_xy_t = [wp.to_torch(self._views(rt.group, rt.group.state_0)[0])[:, :2] for rt in self._runtimes]
        """Per group, the torch view of its worlds' base x, y [m] (state_0 stays the groups' current state)."""
        self.env_robot = torch.as_tensor(np.concatenate(env_robot), dtype=torch.long, device=self.device)
        self._robot_env_count = torch.bincount(self.env_robot, minlength=len(self.robot_names)).clamp(min=1)

    def _make_runtime(self, g: RobotGroup, controller: CpgController, stepper: GroupStepper, rows: slice):
        dev, worlds = self.wp_device, g.world_count

        def f32(values) -> wp.array:
            return wp.array(np.asarray(values, dtype=np.float32), dtype=float, device=dev)

        rpy_at_reset = wp.zeros(worlds, dtype=wp.vec3, device=dev)
        nominal_height = f32(g.world_param(lambda a: a.params.nominal_base_z))
        time_out_length = wp.full(worlds, self.cfg.max_episode_length, dtype=int, device=dev)
        t = self.cfg.termination
        termination = filled(
            TerminationModel,
            nominal_height=nominal_height,
            time_out_length=time_out_length,
            min_height_fraction=t.min_height_fraction,
            max_tilt=t.max_tilt,
            base_contact_height=t.base_contact_height,
        )
        terms = TermInputs(
            control_dt=self.cfg.control_dt,
            forward_max=self.cfg.v_max * self.cfg.control_dt,
            lin_vel_sigma=self.cfg.reward.lin_vel_sigma,
            yaw_rate_sigma=self.cfg.reward.yaw_rate_sigma,
            motion=self._motion[rows],
            command=self._command[rows],
            rpy_at_reset=rpy_at_reset,
            action_raw=self._action_raw[rows],
            action=self._action[rows],
            action_prev=self._action_prev[rows],
        )
        nominal_q = f32(g.world_param(lambda a: a.params.nominal_q.reshape(-1)))
        foot_radius = f32(g.world_param(lambda a: a.params.foot_radius))
        seed_key: wp.array = wp.array(world_seed_keys(g), dtype=int, device=dev)
        return _GroupRuntime(
            group=g,
            controller=controller,
            stepper=stepper,
            rows=rows,
            nominal_height=nominal_height,
            nominal_q=nominal_q,
            foot_radius=foot_radius,
            base_pose=wp.zeros(worlds, dtype=wp.vec3, device=dev),
            joint_qd_prev=wp.zeros((worlds, g.joint_count), dtype=float, device=dev),
            rpy_at_reset=rpy_at_reset,
            seed_key=seed_key,
            time_out_length=time_out_length,
            world_mask=wp.zeros(worlds + 1, dtype=bool, device=dev),
            foot_contact=wp.zeros((worlds, 4), dtype=float, device=dev),
            yaw_since_reset=wp.zeros(worlds, dtype=float, device=dev),
            command_steps_left=wp.zeros(worlds, dtype=int, device=dev),
            reward_inputs=terms,
            reward_launches=reward_launches(terms, self.cfg.reward.active_weights, self._reward_terms[rows]),
            termination=termination,
            reset_model=self._reset_model(g, controller, nominal_q, nominal_height, seed_key, rows),
            observation_model=self._observation_model(g, foot_radius),
            perturbation_model=self._perturbation_model(seed_key),
        )

    def _perturbation_model(self, seed_key: wp.array) -> kp.PerturbationModel:
        cfg, p = self.cfg, self.cfg.perturbations
        return filled(
            kp.PerturbationModel,
            seed=cfg.seed,
            world_seed_key=seed_key,
            motor_strength=wp.vec2(*p.motor_strength),
            kp_scale=wp.vec2(*p.kp_scale),
            kd_scale=wp.vec2(*p.kd_scale),
            latency_steps=wp.vec2i(*p.action_latency_steps),
            push_velocity=wp.vec2(*p.push_velocity),
            push_direction=wp.vec2(*p.push_direction_rad),
            push_interval_steps=wp.vec2i(*p.push_interval_steps(cfg.control_dt)),
        )

    def _reset_model(
        self,
        g: RobotGroup,
        controller: CpgController,
        nominal_q: wp.array,
        nominal_height: wp.array,
        seed_key: wp.array,
        rows: slice,
    ) -> k.ResetModel:
        cfg, reset = self.cfg, self.cfg.reset
        return filled(
            k.ResetModel,
            q_index=g.q_index,
            nominal_q=nominal_q,
            nominal_height=nominal_height,
            world_seed_key=seed_key,
            spawn_point=self._spawn_point[rows],
            action_rest=self._action_rest,
            seed=cfg.seed,
            yaw_range=reset.yaw_range,
            joint_noise=reset.joint_noise,
            drop_height=reset.drop_height,
            random_phase=int(reset.random_phase),
            start_in_gait=int(reset.start_in_gait),
            gait_offset=controller.gait_offset,
            mu_min=MU_MIN,
            episode_steps=cfg.max_episode_length,
            spread_time_outs=int(reset.spread_time_outs),
        )

    def _observation_model(self, g: RobotGroup, foot_radius: wp.array) -> ObservationModel:
        heights, origin_x, origin_y, spacing = self._ground_args()
        return filled(
            ObservationModel,
            offsets=self._obs_offsets,
            foot_shape=g.foot_shape,
            foot_radius=foot_radius,
            shape_body=g.model.shape_body,
            shape_transform=g.model.shape_transform,
            ground_heights=heights,
            ground_origin_x=origin_x,
            ground_origin_y=origin_y,
            ground_spacing=spacing,
            contact_height=FOOT_CONTACT_HEIGHT,
        )

    # ------------------------------------------------------------------------------------------
    # The control step (captured as one graph per group)

    def _views(self, g: RobotGroup, state: newton.State) -> tuple[wp.array, wp.array]:
        worlds = g.world_count
        assert state.joint_q is not None and state.joint_qd is not None  # robots have joints
        return (
            state.joint_q.reshape((worlds, g.coord_stride)),
            state.joint_qd.reshape((worlds, g.dof_stride)),
        )

    def _ground_args(self) -> tuple[wp.array, float, float, float]:
        """The kernels' ground: heights (rows, cols) [m], grid origin x, y [m] and spacing [m]."""
        grid = self.ground_grid
        return self._ground_heights, float(grid.origin_x), float(grid.origin_y), float(grid.spacing)

    def _simulate_and_evaluate(self, rt: _GroupRuntime) -> None:
        g, cfg, dev = rt.group, self.cfg, self.wp_device
        joint_q, joint_qd = self._views(g, g.state_0)
        self._perturb_step(rt, joint_q, joint_qd)
        wp.launch(
            snapshot_before_step,
            dim=g.world_count,
            inputs=[g.qd_index, joint_q, joint_qd],
            outputs=[rt.base_pose, rt.joint_qd_prev],
            device=dev,
        )
        rt.stepper.step()
        joint_q, joint_qd = self._views(g, g.state_0)
        joint_f = g.control.joint_f
        assert joint_f is not None  # the robots' joints take forces
        motion = self._motion[rt.rows]
        wp.launch(
            measure_base_motion,
            dim=g.world_count,
            inputs=[
                g.qd_index,
                g.base_body,
                g.base_shape,
                g.model.shape_transform,
                g.model.shape_scale,
                *self._ground_args(),
                cfg.control_dt,
                joint_q,
                joint_qd,
                joint_f.reshape((g.world_count, g.dof_stride)),
                g.state_0.body_q,
                rt.base_pose,
                rt.joint_qd_prev,
            ],
            outputs=[motion],
            device=dev,
        )
        for kernel, inputs in rt.reward_launches:
            wp.launch(kernel, dim=g.world_count, inputs=inputs, device=dev)
        wp.launch(
            sum_reward_terms,
            dim=g.world_count,
            inputs=[int(cfg.reward.only_positive_total), motion, self._reward_terms[rt.rows]],
            outputs=[self._reward[rt.rows]],
            device=dev,
        )
        wp.launch(
            evaluate_termination,
            dim=g.world_count,
            inputs=[rt.termination, motion, self._episode_length[rt.rows], self._nan_count],
            outputs=[self._done[rt.rows], self._time_out[rt.rows], self._done_reason[rt.rows]],
            device=dev,
        )

    def _perturb_step(self, rt: _GroupRuntime, joint_q: wp.array, joint_qd: wp.array) -> None:
        """The step's perturbations before the physics: the delayed action the CPG applies, and the pushes."""
        p, rows, dev = self.cfg.perturbations, rt.rows, self.wp_device
        if p.latency_on:
            wp.launch(
                kp.delay_action,
                dim=rt.group.world_count,
                inputs=[self._latency_steps[rows], self._rng_counter, self._action[rows]],
                outputs=[self._action_history[rows], self._action_applied[rows]],
                device=dev,
            )
        if p.pushes_on:
            wp.launch(
                kp.push_bases,
                dim=rt.group.world_count,
                inputs=[rt.perturbation_model, self._rng_counter, joint_q],
                outputs=[self._push_steps_left[rows], joint_qd, self._push_velocity[rows]],
                device=dev,
            )

    def _draw_reset_perturbations(self, rt: _GroupRuntime) -> None:
        """The reset worlds' actuator factors, latency and push timer (after ``reset_done_worlds``)."""
        p, rows, c = self.cfg.perturbations, rt.rows, rt.controller
        if not (p.actuator_on or p.latency_on or p.pushes_on):
            return
        wp.launch(
            kp.draw_reset_perturbations,
            dim=rt.group.world_count,
            inputs=[rt.perturbation_model, self._done[rows], self._rng_counter, self._action[rows]],
            outputs=[
                *(c.torque_scale, c.kp_scale, c.kd_scale, self._latency_steps[rows]),
                *(self._action_history[rows], self._push_steps_left[rows]),
            ],
            device=self.wp_device,
        )

    def _reset_and_observe(self, rt: _GroupRuntime) -> None:
        g, cfg, dev, c = rt.group, self.cfg, self.wp_device, rt.controller
        joint_q, joint_qd = self._views(g, g.state_0)
        rows = rt.rows
        wp.launch(
            k.reset_done_worlds,
            dim=g.world_count,
            inputs=[rt.reset_model, self._done[rows], self._time_out[rows], self._rng_counter],
            outputs=[
                *(joint_q, joint_qd, rt.world_mask, rt.rpy_at_reset, self._episode_length[rows], rt.time_out_length),
                *(c.state, self._action[rows]),
            ],
            device=dev,
        )
        self._draw_reset_perturbations(rt)
        c.restart_targets()  # the reset worlds' new targets, with no rate from their last episode
        # MuJoCo's warm start and applied forces of the reset worlds, then their body poses (masked).
        g.solver.reset(g.state_0, world_mask=rt.world_mask, flags=0)
        q_flat, qd_flat = g.state_0.joint_q, g.state_0.joint_qd
        assert q_flat is not None and qd_flat is not None  # robots have joints
        newton.eval_fk(g.model, q_flat, qd_flat, g.state_0, mask=rt.world_mask[: g.world_count])
        c.measure_feet(g.state_0)
        if cfg.commands.enabled:  # after the resets: a new episode starts with a new command
            commands = cfg.commands
            wp.launch(
                resample_commands,
                dim=g.world_count,
                inputs=[
                    cfg.seed,
                    cfg.command_resample_steps,
                    commands.zero_fraction,
                    wp.vec2(*commands.lin_vel_x),
                    wp.vec2(*commands.lin_vel_y),
                    wp.vec2(*commands.yaw_rate),
                    rt.seed_key,
                    self._done[rt.rows],
                    self._rng_counter,
                    self._command_hold,
                    rt.command_steps_left,
                ],
                outputs=[self._command[rt.rows]],
                device=dev,
            )
        wp.launch(
            write_observation,
            dim=g.world_count,
            inputs=[
                rt.observation_model,
                *(joint_q, joint_qd, g.state_0.body_q, c.foot_pos_b, self._action[rows], c.state),
                *(rt.rpy_at_reset, self._command[rows]),
            ],
            outputs=[rt.foot_contact, self._obs[rows]],
            device=dev,
        )
        p = cfg.perturbations
        if p.noise_on:
            wp.launch(
                kp.add_observation_noise,
                dim=g.world_count,
                inputs=[
                    *(cfg.seed, rt.seed_key, self._obs_noise_scale, int(p.observation_noise_kind == "gaussian")),
                    *(self._rng_counter, self._obs[rows]),
                ],
                outputs=[self._obs_policy[rows]],
                device=dev,
            )
        if cfg.reward.weight("action_rate") > 0.0:  # the next step's rate is against the action the policy observes now
            wp.copy(self._action_prev[rt.rows], self._action[rt.rows])

    def _group_step(self, rt: _GroupRuntime) -> None:
        self._simulate_and_evaluate(rt)
        self._reset_and_observe(rt)

    def _run_control_step(self) -> None:
        """All groups' steps, concurrently on the GPU (fork, one branch per group, join), then the counter."""
        with self._handoff():
            self._streams.fork()
            for branch, rt in enumerate(self._runtimes):
                with self._streams.on(branch):
                    self._dispatch_group_step(branch, rt)
            self._streams.join()
            wp.launch(k.advance_counter, dim=1, inputs=[self._rng_counter], device=self.wp_device)

    def _dispatch_group_step(self, branch: int, rt: _GroupRuntime) -> None:
        graph = self._graphs[branch]
        if not self._use_graph:
            self._group_step(rt)
        elif graph is None:
            self._group_step(rt)  # warm-up: compiles and allocates; the capture below replays the same launches
            with wp.ScopedCapture(device=self.wp_device) as capture:  # on the branch's stream (current)
                self._group_step(rt)
            self._graphs[branch] = capture.graph
        else:
            wp.capture_launch(graph)

    def set_reward(self, reward: RewardConfig) -> None:
        """Change the reward's weights between steps (a training phase): each group's launches are rebuilt and the
        next step captures them anew. A term switched off leaves its column at 0."""
        self.cfg = dataclasses.replace(self.cfg, reward=reward)  # EnvConfig's checks, e.g. command terms
        with self._handoff():
            self._reward_terms.zero_()
        for rt in self._runtimes:
            rt.reward_inputs = dataclasses.replace(
                rt.reward_inputs, lin_vel_sigma=reward.lin_vel_sigma, yaw_rate_sigma=reward.yaw_rate_sigma
            )
            rt.reward_launches = reward_launches(rt.reward_inputs, reward.active_weights, self._reward_terms[rt.rows])
        self._graphs = [None] * len(self._runtimes)

    @property
    def captured(self) -> bool:
        """Whether the control step has been captured as graphs (after the first step, if ``use_graph``)."""
        return any(graph is not None for graph in self._graphs)

    # ------------------------------------------------------------------------------------------
    # VecEnv

    @property
    def episode_length_buf(self) -> torch.Tensor:
        """Control steps since each env's reset, (num_envs,) (a view of the env's Warp buffer)."""
        return self._episode_length_t

    @episode_length_buf.setter
    def episode_length_buf(self, value: torch.Tensor) -> None:
        # rsl-rl assigns random lengths at the start of learning; write into our buffer, keep the view.
        self._episode_length_t.copy_(value.to(self._episode_length_t.dtype))

    def get_observations(self) -> TensorDict:
        # A copy: rsl-rl keeps step t's observations until after step t+1, which rewrites the env's buffer.
        obs = self._obs_t.clone()
        policy = self._obs_policy_t.clone() if self.cfg.perturbations.noise_on else obs
        if self._actor_columns is not None:
            policy = policy[:, self._actor_columns]
        return TensorDict({"policy": policy, "critic": obs}, batch_size=[self.num_envs])

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        if actions.shape != (self.num_envs, self.num_actions):
            raise ValueError(f"actions must have shape {(self.num_envs, self.num_actions)}, got {tuple(actions.shape)}")
        # The CPG's range: the previous action in the next observation reads as the command applied.
        self._action_raw_t.copy_(torch.nan_to_num(actions, nan=0.0))
        self._action_t.copy_(self._action_raw_t.clamp(-1.0, 1.0))
        self._run_control_step()
        if self._grid_spawns is not None:
            self._grid_spawns.after_step(
                self._done_t.bool(),
                torch.cat(self._base_xy_t),
                self._command_t[:, :2] if self.cfg.commands.enabled else self._curriculum_velocity,
                self._episode_length_t.float() * self.cfg.control_dt,
            )
        dones = self._done_t.to(torch.long)
        time_outs = self._time_out_t.bool()
        extras = {"time_outs": time_outs, "log": self._log(dones, time_outs)}
        return self.get_observations(), self._reward_t, dones, extras

    # ------------------------------------------------------------------------------------------
    # Statistics

    def _log(self, dones: torch.Tensor, time_outs: torch.Tensor) -> dict[str, torch.Tensor]:
        fell = (dones.bool() & ~time_outs).float()
        columns = torch.stack([self._stat_column(stat, fell) for stat in self.stat_names], dim=1)
        sums = torch.zeros(len(self.robot_names), len(self.stat_names), device=columns.device)
        sums.index_add_(0, self.env_robot, columns)
        means = sums / self._robot_env_count[:, None]
        log = {
            f"/robot/{name}/{stat}": means[i, j]
            for i, name in enumerate(self.robot_names)
            for j, stat in enumerate(self.stat_names)
        }
        log["/env/nan_resets"] = self._nan_count_t[0].float()
        if self._grid_spawns is not None:
            log.update(self._grid_spawns.log())
        return log

    def terrain_levels(self) -> dict[str, float]:
        """Each robot's mean terrain level over its envs (a grid terrain; empty on other ground). A host read."""
        if self._grid_spawns is None:
            return {}
        levels = self._grid_spawns.mean_levels().tolist()
        return dict(zip(self.robot_names, levels, strict=True))

    def _stat_column(self, stat: str, fell: torch.Tensor) -> torch.Tensor:
        """Per-env values of one of :attr:`stat_names` for the last step."""
        if stat == "forward_velocity":
            return self._motion_t[:, MOTION_COLUMN["forward_velocity"]]
        if stat == "fall_rate":
            return fell
        if stat == "episode_length":
            return self._episode_length_t.float() * self.cfg.control_dt
        if stat == "lin_vel_error":
            return (self.base_lin_vel_h - self._command_t[:, :2]).norm(dim=1)
        if stat == "yaw_rate_error":
            return (self.base_yaw_rate - self._command_t[:, 2]).abs()
        return self._reward_terms_t[:, TERM_NAMES.index(stat.removeprefix("reward_"))]

    @property
    def nan_resets(self) -> int:
        """How many world resets were caused by a non-finite state, since construction."""
        return int(self._nan_count_t[0].item())

    @property
    def applied_actions(self) -> torch.Tensor:
        """The action the CPG applied in the last step, (num_envs, num_actions) in [-1, 1] (a copy; with an action
        latency, the policy's action of that many steps before)."""
        return self._action_applied_t.clone()

    @property
    def push_velocity(self) -> torch.Tensor:
        """The push dealt in the last step, (num_envs, 3): the change of the base's velocity, world frame [m/s];
        zero where none (``PerturbationConfig.push_velocity``). A copy."""
        return self._push_velocity_t.clone()

    # ------------------------------------------------------------------------------------------
    # Velocity commands and the measured base velocities (EnvConfig.commands)

    @property
    def commands(self) -> torch.Tensor:
        """The velocity command each env observes now, (num_envs, 3): (v_x [m/s], v_y [m/s], yaw rate [rad/s]) in
        the base's heading frame (a copy; zeros without ``EnvConfig.commands``)."""
        return self._command_t.clone()

    def set_command(self, commands: torch.Tensor) -> None:
        """Command every env from outside (e.g. ``play --command``): ``commands`` (num_envs, 3) or (3,) for all,
        (v_x [m/s], v_y [m/s], yaw rate [rad/s]) in the heading frame. The env stops drawing commands (resets
        included) until :meth:`resume_command_sampling`; the next observation shows the new command. Between
        steps only (it writes the env's buffers from the host)."""
        if not self.cfg.commands.enabled:
            raise ValueError("set_command: this env takes no commands (EnvConfig.commands.enabled is off)")
        commands = torch.as_tensor(commands, dtype=torch.float32, device=self.device)
        if commands.shape == (COMMAND_DIM,):
            commands = commands.expand(self.num_envs, COMMAND_DIM)
        if commands.shape != (self.num_envs, COMMAND_DIM):
            raise ValueError(
                f"set_command: commands must have shape (3,) or {(self.num_envs, 3)}, got {commands.shape}"
            )
        with self._handoff():
            self._command_t.copy_(commands)
            self._command_hold.fill_(1)
            column = self.obs_layout_slice("command")
            self._obs_t[:, column] = self._command_t  # what the policy sees next
            self._obs_policy_t[:, column] = self._command_t

    def resume_command_sampling(self) -> None:
        """Draw commands again (each env at its next reset or timer), after :meth:`set_command`."""
        with self._handoff():
            self._command_hold.zero_()

    def _block_columns(self, block: str) -> tuple[int, int]:
        column = layout_slice(self.obs_layout, block)
        return column.start, column.stop

    def obs_layout_slice(self, block: str) -> slice:
        """The observation columns of ``block`` (a name of :attr:`obs_layout`)."""
        return layout_slice(self.obs_layout, block)

    @property
    def base_lin_vel_h(self) -> torch.Tensor:
        """The base's mean horizontal velocity over the last step in its heading frame, (num_envs, 2) (v_x, v_y)
        [m/s] (a view: the next step overwrites it; 0 for a world whose state was not finite)."""
        c = MOTION_COLUMN["lin_vel_h"]
        return self._motion_t[:, c : c + 2]

    @property
    def base_yaw_rate(self) -> torch.Tensor:
        """The base's mean yaw rate over the last step, (num_envs,) [rad/s] (a view, like :attr:`base_lin_vel_h`)."""
        return self._motion_t[:, MOTION_COLUMN["yaw_rate"]]

    def metrics(self) -> dict[str, torch.Tensor]:
        """Per-env quantities of the last step, for evaluation (copies; not for the training loop)."""
        c = [rt.controller for rt in self._runtimes]
        with self._handoff():
            for rt in self._runtimes:
                self._measure_yaw_since_reset(rt)
        return {
            "forward_velocity": self._motion_t[:, MOTION_COLUMN["forward_velocity"]].clone(),
            "lateral_velocity": self.base_lin_vel_h[:, 1].clone(),
            "lin_vel_h": self.base_lin_vel_h.clone(),
            "yaw_rate": self.base_yaw_rate.clone(),
            "command": self._command_t.clone(),
            "tilt": self._motion_t[:, MOTION_COLUMN["tilt"]].clone(),
            "cpg_frequency": torch.cat([wp.to_torch(x.omega) for x in c]) / (2.0 * np.pi),
            "cpg_amplitude": torch.cat([wp.to_torch(x.r) for x in c]),
            "cpg_amplitude_command": torch.cat([wp.to_torch(x.mu) for x in c]),
            "cpg_phase": torch.cat([wp.to_torch(x.theta) for x in c]),
            "fell": (self._done_t.bool() & ~self._time_out_t.bool()).clone(),
            "reset": self._done_t.bool().clone(),
            "foot_contact": torch.cat([wp.to_torch(rt.foot_contact) for rt in self._runtimes]),
            "yaw_since_reset": torch.cat([wp.to_torch(rt.yaw_since_reset) for rt in self._runtimes]),
        }

    def _measure_yaw_since_reset(self, rt: _GroupRuntime) -> None:
        """The base's yaw turned since the env's reset [rad], in [-pi, pi], per world of one group (the angle the
        heading observation holds), into ``rt.yaw_since_reset``."""
        g = rt.group
        joint_q, _ = self._views(g, g.state_0)
        wp.launch(
            k.measure_yaw_since_reset,
            dim=g.world_count,
            inputs=[joint_q, rt.rpy_at_reset],
            outputs=[rt.yaw_since_reset],
            device=self.wp_device,
        )
