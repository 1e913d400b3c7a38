"""Paper parameters from geometry: a rule that fills a robot's ``[paper]`` table from its mass and legs.

The paper (Table I) gives each robot its pattern-formation lengths and PD gains by hand. For a robot that is not
in the table (``manyquad robots import``), this rule gives them from two numbers of the robot:

- ``m``: the total mass [kg];
- ``L``: the leg length [m], the sagittal (x-z) lengths of thigh + calf (+ foot segment), i.e. the leg's reach
  when straight; ``R`` below is its reach within the knee limits (:meth:`RobotSpec.reach`).

The rule, each form fitted by least squares on the 16 robots of Table I (:func:`fit_rule`):

- ``h           = c * L``, at most ``H_REACH_CAP * R`` (fitted in log space);
- ``step_length = c * L`` (log space);
- ``clearance   = c * L**p`` (log space; clearance grows slower than the leg);
- ``penetration = c * L`` (linear least squares: ANYmal-B's 0 has no logarithm);
- ``x_offset    = c * L`` on morphology 2 (knees pointing inward, ANYmal, HyQ, Solo, LittleDog), 0 on the others
  (linear least squares on the morphology-2 robots: the paper gives the other robots 0 except Spot-Micro's 1 cm);
- ``kp          = c * (m g L)**p`` (log space: the paper's gains come in classes, 20 / 100 / 200 / 430 / 1400);
- ``kd          = c * kp**p``, applied to the rule's ``kp`` (log space, fitted on the paper's own kp and kd).

Two more forms give actuator limits where a robot file has none (not part of ``[paper]``):

- ``max_torque   = c * (m g L)**p``, fitted on each robot's largest joint torque [N m];
- ``max_velocity = c * sqrt(g / L)``, fitted on each robot's smallest joint speed [rad/s].

:data:`RULE` holds the fitted constants rounded to 4 significant digits; a test refits them from the specs and
compares. ``python -m manyquad.robots.paper_rule`` prints the rule's error per parameter and robot
(:func:`error_table`, the table in ``docs/robots_import.md``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from manyquad.robots.spec import RobotSpec, load_all_specs

GRAVITY = 9.81
"""[m/s^2]"""

H_REACH_CAP = 0.9
"""The rule's h stays below this fraction of the leg's reach within its knee limits (the spec allows 0.95)."""

PAPER_KEYS = ("h", "step_length", "clearance", "penetration", "x_offset", "kp", "kd")
"""The ``[paper]`` fields the rule gives (``mass`` is the robot's own)."""
ACTUATOR_KEYS = ("max_torque", "max_velocity")

RULE: dict[str, tuple[float, float]] = {
    "h": (0.7906, 1.0),
    "step_length": (0.2838, 1.0),
    "clearance": (0.09347, 0.449),
    "penetration": (0.01529, 1.0),
    "x_offset": (0.154, 1.0),
    "kp": (5.367, 0.7162),
    "kd": (0.004171, 1.415),
    "max_torque": (0.6291, 0.9228),
    "max_velocity": (4.013, 0.5),
}
"""Parameter -> (c, p) of its form above (p = 1 or 0.5 where the form fixes it). Units: SI, so c of a form with
p != 1 carries the units that make the result come out in [m], [N m/rad], [N m s/rad], [N m] or [rad/s]."""


@dataclass(frozen=True)
class RobotFeatures:
    """What the rule reads of a robot."""

    mass: float
    """Total mass [kg]."""
    leg_length: float
    """Sagittal thigh + calf (+ foot segment) length [m]."""
    reach: float
    """Largest hip-pitch -> foot distance within the knee limits [m]."""
    morphology: int

    @classmethod
    def of_spec(cls, spec: RobotSpec, mass: float | None = None) -> RobotFeatures:
        """Features of a spec; ``mass`` defaults to the paper's mass (what Table I's gains were chosen for)."""
        return cls(
            mass=spec.paper.mass if mass is None else mass,
            leg_length=leg_length(spec),
            reach=min(spec.reach(leg) for leg in range(4)),
            morphology=spec.morphology,
        )


def leg_length(spec: RobotSpec) -> float:
    """Sagittal (x-z) length of thigh + calf (+ foot segment) of the front-left leg [m]."""
    leg = spec.leg
    vectors = [leg.thigh, leg.calf] + ([leg.foot] if leg.foot is not None else [])
    return float(sum(math.hypot(v[0], v[2]) for v in vectors))


def rule_values(features: RobotFeatures, rule: Mapping[str, tuple[float, float]] = RULE) -> dict[str, float]:
    """The rule's ``[paper]`` values (and actuator fallbacks) for one robot, SI units."""
    m, length = features.mass, features.leg_length
    weight_lever = m * GRAVITY * length  # [N m]: the robot's weight on a lever of one leg length

    def power(key: str, x: float) -> float:
        c, p = rule[key]
        return c * x**p

    kp = power("kp", weight_lever)
    return {
        "h": min(power("h", length), H_REACH_CAP * features.reach),
        "step_length": power("step_length", length),
        "clearance": power("clearance", length),
        "penetration": power("penetration", length),
        "x_offset": power("x_offset", length) if features.morphology == 2 else 0.0,
        "kp": kp,
        "kd": power("kd", kp),
        "max_torque": power("max_torque", weight_lever),
        "max_velocity": power("max_velocity", GRAVITY / length),
    }


# ---------------------------------------------------------------------------------------------
# Fitting and errors


def _fit_log(y: np.ndarray, x: np.ndarray, power: float | None) -> tuple[float, float]:
    """Least squares of ``log y = log c + p log x``; ``power`` fixes p, else it is fitted too."""
    ly, lx = np.log(y), np.log(x)
    if power is not None:
        return float(np.exp(np.mean(ly - power * lx))), power
    a, b = np.linalg.lstsq(np.stack([np.ones_like(lx), lx], axis=1), ly, rcond=None)[0]
    return float(np.exp(a)), float(b)


def _fit_linear(y: np.ndarray, x: np.ndarray) -> tuple[float, float]:
    """Least squares of ``y = c x`` (through the origin)."""
    return float(x @ y / (x @ x)), 1.0


def _paper_table(specs: Mapping[str, RobotSpec]) -> dict[str, np.ndarray]:
    rows: dict[str, list[float]] = {key: [] for key in (*PAPER_KEYS, *ACTUATOR_KEYS, "mass", "length", "morphology")}
    for spec in specs.values():
        for key in PAPER_KEYS:
            rows[key].append(getattr(spec.paper, key))
        rows["max_torque"].append(max(spec.joints.max_torque))
        rows["max_velocity"].append(min(spec.joints.max_velocity))
        rows["mass"].append(spec.paper.mass)
        rows["length"].append(leg_length(spec))
        rows["morphology"].append(spec.morphology)
    return {key: np.array(values, dtype=np.float64) for key, values in rows.items()}


def fit_rule(specs: Mapping[str, RobotSpec] | None = None, digits: int = 4) -> dict[str, tuple[float, float]]:
    """Fit the rule's constants on the Table I robots (default: the committed specs), rounded to ``digits``
    significant digits (:data:`RULE` is this function's output)."""
    t = _paper_table(load_all_specs() if specs is None else specs)
    length, lever = t["length"], t["mass"] * GRAVITY * t["length"]
    inward = t["morphology"] == 2
    fitted = {
        "h": _fit_log(t["h"], length, 1.0),
        "step_length": _fit_log(t["step_length"], length, 1.0),
        "clearance": _fit_log(t["clearance"], length, None),
        "penetration": _fit_linear(t["penetration"], length),
        "x_offset": _fit_linear(t["x_offset"][inward], length[inward]),
        "kp": _fit_log(t["kp"], lever, None),
        "kd": _fit_log(t["kd"], t["kp"], None),
        "max_torque": _fit_log(t["max_torque"], lever, None),
        "max_velocity": _fit_log(t["max_velocity"], GRAVITY / length, 0.5),
    }
    return {key: (_round(c, digits), _round(p, digits)) for key, (c, p) in fitted.items()}


def _round(x: float, digits: int) -> float:
    return float(f"{x:.{digits}g}")


@dataclass(frozen=True)
class RuleError:
    robot: str
    key: str
    paper: float
    rule: float

    @property
    def relative(self) -> float | None:
        """``rule / paper - 1``, or None where the paper's value is 0."""
        return self.rule / self.paper - 1.0 if self.paper != 0.0 else None


def rule_errors(
    specs: Mapping[str, RobotSpec] | None = None, rule: Mapping[str, tuple[float, float]] = RULE
) -> list[RuleError]:
    """The rule against Table I (and the specs' actuator limits), per robot and parameter."""
    specs = load_all_specs() if specs is None else specs
    out = []
    for name, spec in specs.items():
        values = rule_values(RobotFeatures.of_spec(spec), rule)
        table = {key: getattr(spec.paper, key) for key in PAPER_KEYS}
        table["max_torque"] = max(spec.joints.max_torque)
        table["max_velocity"] = min(spec.joints.max_velocity)
        out += [RuleError(name, key, table[key], values[key]) for key in (*PAPER_KEYS, *ACTUATOR_KEYS)]
    return out


def error_table(specs: Mapping[str, RobotSpec] | None = None) -> str:
    """Markdown table of the rule's error per robot (rows) and parameter (columns): relative error in %, or the
    absolute error in mm where the paper's value is 0; then the RMS and largest relative error per parameter."""
    errors = rule_errors(specs)
    keys = (*PAPER_KEYS, *ACTUATOR_KEYS)
    robots = list(dict.fromkeys(e.robot for e in errors))
    cell = {(e.robot, e.key): e for e in errors}
    lines = ["| robot | " + " | ".join(keys) + " |", "|---" * (len(keys) + 1) + "|"]
    for robot in robots:
        lines.append(f"| {robot} | " + " | ".join(_cell(cell[robot, key]) for key in keys) + " |")
    rms, worst = [], []
    for key in keys:
        rel = np.array([e.relative for e in errors if e.key == key and e.relative is not None])
        rms.append(f"{100 * np.sqrt(np.mean(rel**2)):.0f} %")
        worst.append(f"{100 * np.max(np.abs(rel)):.0f} %")
    lines.append("| RMS | " + " | ".join(rms) + " |")
    lines.append("| max | " + " | ".join(worst) + " |")
    return "\n".join(lines)


def _cell(e: RuleError) -> str:
    rel = e.relative
    if rel is None:
        return f"{1000 * (e.rule - e.paper):+.0f} mm"
    return f"{100 * rel:+.0f} %"


def rule_text(rule: Mapping[str, tuple[float, float]] = RULE) -> str:
    """The rule with its constants, one line per parameter (SI units)."""
    c = rule
    return "\n".join(
        [
            f"h            = {c['h'][0]} * L  (at most {H_REACH_CAP} * reach)",
            f"step_length  = {c['step_length'][0]} * L",
            f"clearance    = {c['clearance'][0]} * L^{c['clearance'][1]}",
            f"penetration  = {c['penetration'][0]} * L",
            f"x_offset     = {c['x_offset'][0]} * L  (morphology 2; else 0)",
            f"kp           = {c['kp'][0]} * (m g L)^{c['kp'][1]}",
            f"kd           = {c['kd'][0]} * kp^{c['kd'][1]}",
            f"max_torque   = {c['max_torque'][0]} * (m g L)^{c['max_torque'][1]}  (only if the file has none)",
            f"max_velocity = {c['max_velocity'][0]} * (g / L)^{c['max_velocity'][1]}  (only if the file has none)",
        ]
    )


if __name__ == "__main__":
    print(rule_text())
    print()
    print(error_table())
