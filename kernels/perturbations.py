"""Perturbations drawn on the device (``EnvConfig.perturbations``): the actuator factors and the latency at reset, the
action's delay, the pushes and the observation noise at every control step.

Every kernel is launched per topology group with ``dim = world_count`` and draws from its own stream,
``rand_init(seed + salt, world_seed_key + counter * 104729)`` (the reset's scheme, ``env_step.reset_done_worlds``, with
one salt per term): turning one term on changes no other term's numbers, and a captured step draws fresh numbers on
every replay (the counter is a device array).
"""

import warp as wp

from .base_state import base_quat, quat_to_rpy
from .perturbation_streams import RNG_STRIDE, SALT_ACTUATOR, SALT_LATENCY, SALT_NOISE, SALT_PUSH

wp.set_module_options({"enable_backward": False})


@wp.struct
class PerturbationModel:
    """What the reset's and the pushes' draws read: the seed, each world's key, the config's ranges."""

    seed: int
    world_seed_key: wp.array[int]
    """(worlds,) the world's key into the random numbers (``world_seed_keys``)."""
    motor_strength: wp.vec2
    """Range [lo, hi] of the factor on the joint torques and their limit [-]."""
    kp_scale: wp.vec2
    """Range [lo, hi] of the factor on Kp [-]."""
    kd_scale: wp.vec2
    """Range [lo, hi] of the factor on Kd [-]."""
    latency_steps: wp.vec2i
    """Range [lo, hi] of the action's latency [control steps]."""
    push_velocity: wp.vec2
    """Range [lo, hi] of a push's change of the base's horizontal velocity [m/s]."""
    push_direction: wp.vec2
    """Range [lo, hi] of a push's direction [rad], from the base's heading (its x axis turned by its yaw only;
    counter-clockwise seen from above: pi/2 pushes towards the base's left)."""
    push_interval_steps: wp.vec2i
    """Range [lo, hi] of the control steps from a reset or a push to the next push, lo >= 1."""


@wp.func
def world_rng(seed: int, salt: int, key: int, counter: int) -> wp.uint32:
    """The random stream of one world, one term and one control step."""
    return wp.rand_init(seed + salt, key + counter * RNG_STRIDE)


@wp.func
def uniform_in(lo_hi: wp.vec2, u: float) -> float:
    """``lo + (hi - lo) u`` for u uniform in [0, 1): a draw in the range (``lo`` when the range is empty). The
    caller draws ``u = wp.randf(rng)`` itself: a ``wp.func`` gets a copy of the random state, so a draw inside one
    would not advance the caller's, and two draws in a row would repeat."""
    return lo_hi[0] + (lo_hi[1] - lo_hi[0]) * u


@wp.func
def int_in(lo_hi: wp.vec2i, u: float) -> int:
    """An integer uniform in [lo, hi] for u uniform in [0, 1) (drawn by the caller, as for ``uniform_in``)."""
    return wp.min(lo_hi[0] + int(u * float(lo_hi[1] - lo_hi[0] + 1)), lo_hi[1])


@wp.func
def push_velocity_change(magnitude: float, angle: float) -> wp.vec3:
    """A push's change of the base's velocity in the world frame [m/s]: ``magnitude`` [m/s] along the horizontal
    direction at ``angle`` [rad] from the world's x axis."""
    return wp.vec3(magnitude * wp.cos(angle), magnitude * wp.sin(angle), 0.0)


@wp.kernel
def draw_reset_perturbations(
    # Model:
    model: PerturbationModel,
    # Data in:
    done_in: wp.array[int],
    rng_counter: wp.array[int],
    action_in: wp.array2d[float],
    # Data out:
    torque_scale_out: wp.array[float],
    kp_scale_out: wp.array[float],
    kd_scale_out: wp.array[float],
    latency_steps_out: wp.array[int],
    action_history_out: wp.array3d[float],
    push_steps_left_out: wp.array[int],
):
    """Each done world's actuator factors, latency and first push time, drawn uniformly in their ranges; its action
    history filled with the new episode's previous action (``action_in``, the rest action: what a latency applies
    before the episode's first action). Launch after ``reset_done_worlds``."""
    w = wp.tid()
    if done_in[w] == 0:
        return
    key, counter = model.world_seed_key[w], rng_counter[0]
    rng = world_rng(model.seed, SALT_ACTUATOR, key, counter)
    torque_scale_out[w] = uniform_in(model.motor_strength, wp.randf(rng))
    kp_scale_out[w] = uniform_in(model.kp_scale, wp.randf(rng))
    kd_scale_out[w] = uniform_in(model.kd_scale, wp.randf(rng))
    rng = world_rng(model.seed, SALT_LATENCY, key, counter)
    latency_steps_out[w] = int_in(model.latency_steps, wp.randf(rng))
    for slot in range(action_history_out.shape[1]):
        for a in range(action_history_out.shape[2]):
            action_history_out[w, slot, a] = action_in[w, a]
    rng = world_rng(model.seed, SALT_PUSH, key, counter)
    push_steps_left_out[w] = int_in(model.push_interval_steps, wp.randf(rng))


@wp.kernel
def delay_action(
    # Data in:
    latency_steps_in: wp.array[int],
    rng_counter: wp.array[int],
    action_in: wp.array2d[float],
    # Data in/out:
    action_history: wp.array3d[float],
    # Data out:
    action_out: wp.array2d[float],
):
    """The action a world applies this control step: its action of ``latency_steps_in[w]`` steps ago.

    ``action_history`` is a ring of the last S actions, (worlds, S, actions) with S > the latency; step c (the
    counter) writes ``action_in`` into slot ``c mod S`` and reads slot ``(c - k) mod S``."""
    w = wp.tid()
    slots = action_history.shape[1]
    counter = rng_counter[0]
    slot = counter % slots
    read = (counter - latency_steps_in[w] + slots) % slots
    for a in range(action_in.shape[1]):
        action_history[w, slot, a] = action_in[w, a]
    for a in range(action_in.shape[1]):
        action_out[w, a] = action_history[w, read, a]


@wp.kernel
def push_bases(
    # Model:
    model: PerturbationModel,
    # Data in:
    rng_counter: wp.array[int],
    joint_q: wp.array2d[float],
    # Data in/out:
    push_steps_left: wp.array[int],
    joint_qd: wp.array2d[float],
    # Data out:
    push_velocity_out: wp.array[wp.vec3],
):
    """Count each world down to its next push; at 0 add a push (``push_velocity_change``, magnitude and direction
    drawn, the direction from the base's heading) to the base's linear velocity (``joint_qd[w, 0:3]``: the free
    joint's COM velocity in the world frame, which MuJoCo reads at its next step) and draw the time to the next one.
    ``push_velocity_out`` holds each world's last push [m/s] (zero in a step without one)."""
    w = wp.tid()
    left = push_steps_left[w] - 1
    push_velocity_out[w] = wp.vec3(0.0)
    if left > 0:
        push_steps_left[w] = left
        return
    rng = world_rng(model.seed, SALT_PUSH + 1, model.world_seed_key[w], rng_counter[0])
    magnitude = uniform_in(model.push_velocity, wp.randf(rng))
    heading = quat_to_rpy(base_quat(joint_q, w))[2]
    dv = push_velocity_change(magnitude, heading + uniform_in(model.push_direction, wp.randf(rng)))
    for i in range(3):
        joint_qd[w, i] = joint_qd[w, i] + dv[i]
    push_velocity_out[w] = dv
    push_steps_left[w] = int_in(model.push_interval_steps, wp.randf(rng))


@wp.kernel
def add_observation_noise(
    # Model:
    seed: int,
    world_seed_key: wp.array[int],
    noise_scale: wp.array[float],
    gaussian: int,
    # Data in:
    rng_counter: wp.array[int],
    obs_in: wp.array2d[float],
    # Data out:
    obs_out: wp.array2d[float],
):
    """The actor's observation: ``obs_in + s_i n`` per entry i, with ``s_i = noise_scale[i]`` (in the entry's units)
    and n uniform in [-1, 1) (``gaussian = 0``) or standard normal (``gaussian = 1``), one draw per entry."""
    w = wp.tid()
    rng = world_rng(seed, SALT_NOISE, world_seed_key[w], rng_counter[0])
    for i in range(obs_in.shape[1]):
        n = float(0.0)
        if gaussian != 0:
            n = wp.randn(rng)
        else:
            n = 2.0 * wp.randf(rng) - 1.0
        obs_out[w, i] = obs_in[w, i] + noise_scale[i] * n
