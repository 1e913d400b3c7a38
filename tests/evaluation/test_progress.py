"""The progress lines of long rollouts (play's goal, the open-loop sweep)."""

import re

from manyquad.evaluation.progress import RolloutProgress, progress_line


def test_a_rollout_reports_every_two_simulated_seconds_with_its_rate_and_eta():
    lines: list[str] = []
    report = RolloutProgress(lines.append, "goal, zero command", steps=1000, envs=32, control_dt=0.01, every_s=2.0)
    for step in range(1000):
        report.step(step)
    assert [re.match(r"goal, zero command: (\S+) s simulated", line).group(1) for line in lines] == [
        "2.0/10.0",
        "4.0/10.0",
        "6.0/10.0",
        "8.0/10.0",
    ]
    assert all(", 32 envs, " in line and " env steps/s, ETA " in line for line in lines), lines


def test_the_line_s_rate_and_eta_follow_from_the_steps_done_and_the_time_taken():
    # 250 of 1000 steps in 5 s: 50 steps/s, so 100 env steps/s over 2 envs and 15 s for the 750 steps left.
    line = progress_line("play", step=250, steps=1000, envs=2, elapsed=5.0, control_dt=0.02)
    assert line == "play: 5.0/20.0 s simulated, 2 envs, 100 env steps/s, ETA 15 s"
