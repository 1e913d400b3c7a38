"""Two evaluations of the same robots side by side: ``manyquad compare BEFORE AFTER``.

Reads two ``report.json`` files that ``manyquad eval`` wrote and makes the before/after table of docs/results.md's
issue-14 sections (velocity, falls, the CPG command spreads in the goal's three readings, and the goal after), with
a line of counts under it, so that each such table comes from one command. Two evaluations of other lengths,
warm-ups or env counts do not compare like for like (falls are summed over envs): the comparison says so.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from manyquad.errors import ManyquadError
from manyquad.evaluation.report import row_field, table_cell
from manyquad.evaluation.smooth_goal import READINGS, with_smooth_goal

REQUIRED_FIELDS = (
    "robot",
    "forward_velocity",
    "paper_forward_velocity",
    "falls",
    "cpg_frequency_hz.std",
    "cpg_frequency_hz.time_std",
    "stepping_frequency_hz.std",
    "cpg_amplitude.std",
    "cpg_amplitude.time_std",
)
"""What a robot's row needs for the comparison (dotted: a field of a block)."""

MAY_BE_NULL = ("paper_forward_velocity", "stepping_frequency_hz.std")
"""Fields an evaluation leaves null: no paper velocity in the text; no step of the rollout kept a phase rate."""

SETTINGS = ("seconds", "warmup_s")
"""The evaluation's settings that must agree for a like-for-like comparison (with the envs per robot)."""

SPREADS = (
    ("cpg_frequency_hz.std", "f std pooled"),
    ("cpg_frequency_hz.time_std", "f std per leg"),
    ("stepping_frequency_hz.std", "f stepped std"),
    ("cpg_amplitude.std", "r std pooled"),
)
"""The spread columns, each as before / after: dotted key, header."""


def load_report(path: str | Path) -> dict[str, Any]:
    """One evaluation: ``path`` is its ``report.json`` or the folder holding it (``manyquad eval --out``).
    Raises :class:`ManyquadError` naming the file and, for a row that lacks a field, the robot and the field."""
    path = Path(path)
    file = path / "report.json" if path.is_dir() else path
    try:
        report = json.loads(file.read_text())
    except FileNotFoundError:
        message = f"{file}: no such evaluation report (`manyquad eval --out DIR` writes DIR/report.json)"
        raise ManyquadError(message) from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ManyquadError(f"{file}: not a readable evaluation report ({exc})") from None
    rows = report.get("robots") if isinstance(report, dict) else None
    if not isinstance(rows, list) or not rows:
        raise ManyquadError(f"{file}: field 'robots' must be a non-empty list of per-robot rows")
    for i, row in enumerate(rows):
        name = row.get("robot", f"row {i}") if isinstance(row, dict) else f"row {i}"
        for dotted in REQUIRED_FIELDS:
            try:
                value = row_field(row, dotted)
            except KeyError:
                raise ManyquadError(
                    f"{file}: robot {name} has no field '{dotted}' (written by an older `manyquad eval`? run it again)"
                ) from None
            numeric = isinstance(value, (int, float)) and not isinstance(value, bool)
            if dotted != "robot" and not numeric and not (value is None and dotted in MAY_BE_NULL):
                raise ManyquadError(f"{file}: robot {name}'s field '{dotted}' must be a number, got {value!r}")
    report["path"] = str(file)
    return report


def paired_rows(
    before: dict[str, Any], after: dict[str, Any]
) -> tuple[list[tuple[dict[str, Any], dict[str, Any]]], list[str]]:
    """The robots both reports hold, in ``after``'s order, as (before, after) rows with the smooth goal's verdicts
    (recomputed, so older reports compare by today's goal); and the robots only one of them holds."""
    rows_before = {row["robot"]: row for row in with_smooth_goal(before["robots"])}
    rows_after = with_smooth_goal(after["robots"])
    pairs = [(rows_before[row["robot"]], row) for row in rows_after if row["robot"] in rows_before]
    names_after = {row["robot"] for row in rows_after}
    unpaired = [name for name in rows_before if name not in names_after]
    unpaired += [row["robot"] for row in rows_after if row["robot"] not in rows_before]
    if not pairs:
        raise ManyquadError(f"{before['path']} and {after['path']} share no robot")
    return pairs, unpaired


def setting_differences(before: dict[str, Any], after: dict[str, Any]) -> list[str]:
    """How the two evaluations' settings differ (seconds, warm-up, envs per robot); empty when alike."""
    differences = [
        f"{key} {before.get(key)} / {after.get(key)}" for key in SETTINGS if before.get(key) != after.get(key)
    ]
    envs = before["robots"][0].get("envs"), after["robots"][0].get("envs")
    if envs[0] != envs[1]:
        differences.append(f"envs per robot {envs[0]} / {envs[1]}")
    return differences


def _pair(before: dict[str, Any], after: dict[str, Any], key: str, fmt: str) -> str:
    return " / ".join(table_cell(row, key, fmt) for row in (before, after))


def comparison_markdown(pairs: Sequence[tuple[dict[str, Any], dict[str, Any]]]) -> str:
    """The before/after table: velocity, falls and the spreads as "before / after", the goal's verdicts after."""
    goals = [(key, reading.replace("_", " ")) for reading, (key, *_) in READINGS.items()]
    head = ["robot", "v_x before / after", "falls before / after", *(h for _, h in SPREADS)]
    head += [f"{label} goal after" for _, label in goals]
    lines = ["| " + " | ".join(head) + " |", "|---|" + "---:|" * (2 + len(SPREADS)) + "---|" * len(goals)]
    for b, a in pairs:
        cells = [a["robot"], _pair(b, a, "forward_velocity", "{:.2f}"), _pair(b, a, "falls", "{:g}")]
        cells += [_pair(b, a, key, "{:.2f}") for key, _ in SPREADS]
        cells += [a[key] for key, _ in goals]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def comparison_summary(pairs: Sequence[tuple[dict[str, Any], dict[str, Any]]]) -> str:
    """One line: robots meeting the goal in each reading, and falls in all, before -> after."""
    counts = []
    for reading, (key, *_) in READINGS.items():
        met = [sum(pair[side][key] == "yes" for pair in pairs) for side in (0, 1)]
        counts.append(f"{reading} {met[0]} -> {met[1]}")
    falls = [sum(pair[side]["falls"] for pair in pairs) for side in (0, 1)]
    return f"smooth goal of {len(pairs)} robots: {', '.join(counts)}; falls {falls[0]} -> {falls[1]}"


def compare_reports(before_path: str | Path, after_path: str | Path) -> str:
    """The whole comparison as Markdown: which files, any setting that differs, the table, the counts."""
    before, after = load_report(before_path), load_report(after_path)
    pairs, unpaired = paired_rows(before, after)
    lines = [f"before: `{before.get('checkpoint', before['path'])}`, after: `{after.get('checkpoint', after['path'])}`"]
    differences = setting_differences(before, after)
    if differences:
        lines.append(f"**not like for like** (before / after): {'; '.join(differences)}")
    if unpaired:
        lines.append(f"in one report only (left out): {', '.join(unpaired)}")
    return "\n\n".join([*lines, comparison_markdown(pairs), comparison_summary(pairs)]) + "\n"
