"""Evaluation reports: one Markdown and one JSON file per robot, and a summary of all robots in both formats."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from manyquad.files import write_text

TABLE_COLUMNS = (
    ("forward_velocity", "v_x [m/s]", "{:.3f}"),
    ("forward_velocity_env_sd", "sd over envs", "{:.3f}"),
    ("paper_forward_velocity", "paper v_x", "{:.2f}"),
    ("falls", "falls", "{:d}"),
    ("tilt_deg", "tilt [deg]", "{:.2f}"),
    ("heading_change_deg", "turned [deg]", "{:.1f}"),
    ("cost_of_transport", "CoT", "{:.3f}"),
    ("cpg_frequency_hz.mean", "f [Hz]", "{:.2f}"),
    ("cpg_frequency_hz.std", "f std", "{:.2f}"),
    ("cpg_amplitude.mean", "r", "{:.2f}"),
    ("cpg_amplitude.std", "r std", "{:.2f}"),
    ("duty_factor.mean", "duty", "{:.2f}"),
)
"""Summary table: dotted key into a robot's summary, header, format."""

EVAL_COLUMNS = (
    *TABLE_COLUMNS,
    ("cpg_frequency_hz.time_std", "f std/leg", "{:.2f}"),
    ("cpg_amplitude.time_std", "r std/leg", "{:.2f}"),
    ("stepping_frequency_hz.mean", "f stepped", "{:.2f}"),
    ("stepping_frequency_hz.leg_std", "stepped std/legs", "{:.2f}"),
    ("smooth_goal", "smooth goal", "{}"),
    ("smooth_goal_over_time", "smooth per leg", "{}"),
    ("smooth_goal_stepped", "smooth stepped", "{}"),
)
"""``manyquad eval``'s table: the summary, each leg's CPG command spread over time, the frequency the legs step at
and how much it differs between them, and the smooth-CPG goal in its three readings
(:mod:`manyquad.evaluation.smooth_goal`)."""


def row_field(row: dict[str, Any], dotted: str) -> Any:
    """A robot row's field by dotted key (``"cpg_frequency_hz.std"``); KeyError when a part of it is missing."""
    value: Any = row
    for part in dotted.split("."):
        if not isinstance(value, dict) or part not in value:
            raise KeyError(dotted)
        value = value[part]
    return value


def table_cell(row: dict[str, Any], key: str, fmt: str) -> str:
    """One table cell: the field formatted, ``n/a`` where it is null."""
    value = row_field(row, key)
    return "n/a" if value is None else fmt.format(value)


def markdown_table(rows: Sequence[dict[str, Any]], columns=TABLE_COLUMNS) -> str:
    """The rows as one Markdown table, a line per robot."""
    head = "| robot | " + " | ".join(h for _, h, _ in columns) + " |"
    rule = "|---|" + "---:|" * len(columns)
    body = ["| " + " | ".join([row["robot"], *(table_cell(row, k, f) for k, _, f in columns)]) + " |" for row in rows]
    return "\n".join([head, rule, *body])


def text_table(rows: Sequence[dict[str, Any]], columns=TABLE_COLUMNS, first: str = "robot") -> str:
    """The rows as a fixed-width text table (for the terminal)."""
    cells = [[str(row[first])] + [table_cell(row, k, f) for k, _, f in columns] for row in rows]
    headers = [first] + [h for _, h, _ in columns]
    widths = [max(len(x) for x in col) for col in zip(headers, *cells, strict=True)]

    def line(values: list[str]) -> str:
        return "  ".join(v.rjust(w) if i else v.ljust(w) for i, (v, w) in enumerate(zip(values, widths, strict=True)))

    return "\n".join([line(headers), *(line(c) for c in cells)])


def robot_markdown(row: dict[str, Any], meta: dict[str, Any], figures: Sequence[str] = ()) -> str:
    """One robot's report in Markdown."""
    cot = row["cost_of_transport"]
    f, r, duty = row["cpg_frequency_hz"], row["cpg_amplitude"], row["duty_factor"]
    lines = [
        f"# {row['robot']}: evaluation",
        "",
        f"Policy `{meta['checkpoint']}`, {row['seconds']:g} s of simulated time (after {meta['warmup_s']:g} s warm-up),"
        f" {row['envs']} env, deterministic (actor mean), device `{meta['device']}`.",
        "",
        "| quantity | value |",
        "|---|---:|",
        f"| mean forward velocity [m/s] | {row['forward_velocity']:.3f} (std {row['forward_velocity_std']:.3f}) |",
        f"| forward distance [m] | {row['distance_m']:.3f} |",
        f"| falls | {row['falls']} |",
        f"| mean tilt [deg] | {row['tilt_deg']:.2f} |",
        f"| mean heading change since reset [deg] | {row['heading_change_deg']:.1f} |",
        f"| robot mass [kg] | {row['mass_kg']:.2f} |",
        f"| joint work sum abs(tau qd) dt [J] | {row['energy_j']:.2f} |",
        f"| cost of transport [-] | {'n/a (no forward distance)' if cot is None else f'{cot:.3f}'} |",
        f"| CPG frequency [Hz], mean / std / FR mean | {f['mean']:.3f} / {f['std']:.3f} / {f['fr_mean']:.3f} |",
        f"| CPG frequency [Hz], std per leg over time / FR's | {f['time_std']:.3f} / {f['fr_time_std']:.3f} |",
        f"| CPG amplitude r, mean / std / FR mean | {r['mean']:.3f} / {r['std']:.3f} / {r['fr_mean']:.3f} |",
        f"| CPG amplitude r, std per leg over time / FR's | {r['time_std']:.3f} / {r['fr_time_std']:.3f} |",
        _stepping_line(row["stepping_frequency_hz"]),
        f"| duty factor, mean over legs | {duty['mean']:.3f} |",
        "| duty factor FL / FR / HL / HR | " + " / ".join(f"{x:.3f}" for x in duty["per_leg"]) + " |",
    ]
    if figures:
        lines += ["", "Figures (all robots): " + ", ".join(f"[{Path(p).name}]({Path(p).name})" for p in figures)]
    return "\n".join(lines) + "\n"


def _stepping_line(stepped: dict[str, Any]) -> str:
    label = "| phase rate stepped [Hz], FL / FR / HL / HR; std over legs / per leg over time / pooled |"
    if stepped["per_leg"] is None:
        return label + " n/a |"
    legs = " / ".join(f"{x:.3f}" for x in stepped["per_leg"])
    return f"{label} {legs}; {stepped['leg_std']:.3f} / {stepped['time_std']:.3f} / {stepped['std']:.3f} |"


def write_reports(
    out_dir: str | Path,
    rows: Sequence[dict[str, Any]],
    meta: dict[str, Any],
    figures: Sequence[str] = (),
    columns: Sequence[tuple[str, str, str]] = TABLE_COLUMNS,
) -> list[Path]:
    """``<robot>.md``/``<robot>.json`` per robot, ``report.md``/``report.json`` for all; returns the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for row in rows:
        md = out / f"{row['robot']}.md"
        write_text(md, robot_markdown(row, meta, figures))
        js = out / f"{row['robot']}.json"
        write_text(js, json.dumps({**meta, "robot": row}, indent=2, allow_nan=False) + "\n")
        paths += [md, js]
    summary = out / "report.json"
    everything = {**meta, "figures": [Path(p).name for p in figures], "robots": list(rows)}
    write_text(summary, json.dumps(everything, indent=2, allow_nan=False) + "\n")
    lines = [
        "# Evaluation report",
        "",
        f"Policy `{meta['checkpoint']}`, {meta['seconds']:g} s per robot (statistics after {meta['warmup_s']:g} s),"
        f" {rows[0]['envs'] if rows else 1} env(s) per robot (means; falls summed), deterministic (actor mean)."
        " CoT n/a: the robot made no forward distance.",
        "",
        markdown_table(rows, columns),
        "",
        *[f"![{Path(p).stem}]({Path(p).name})" for p in figures],
    ]
    md = out / "report.md"
    write_text(md, "\n".join(lines) + "\n")
    return [*paths, summary, md]
