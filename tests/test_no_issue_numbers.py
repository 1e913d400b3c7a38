"""Modules, docstrings, comments and tests name concepts (the tracking goal, the smooth-CPG goal), never the issue or
the session they came from, and cite no document that is not in the repository."""

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _git_grep(pattern: str, *paths: str) -> list[str]:
    proc = subprocess.run(
        ["git", "grep", "-nE", pattern, "--", *paths], cwd=ROOT, capture_output=True, text=True, check=False
    )
    assert proc.returncode in (0, 1), proc.stderr  # 1: no match
    return proc.stdout.splitlines()


def test_nothing_in_the_repository_names_an_issue_or_a_session_number():
    hits = _git_grep(r"[Ii]ssue [0-9]|[Ss]ession [0-9]")
    assert not hits, f"{len(hits)} lines name an issue or a session; name the concept instead:\n" + "\n".join(hits[:40])


def test_the_code_cites_no_document_outside_the_repository():
    hits = _git_grep(r"DESIGN\.md|STYLE\.md|NOTES\.md", "src", "kernels", "tests")
    assert not hits, "\n".join(hits)
