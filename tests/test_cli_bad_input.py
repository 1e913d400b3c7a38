"""Bad input on the command line: a short message naming the file, field or argument, a non-zero exit, no
traceback, and nothing simulated or overwritten first. One case per kind of mistake (``CASES``).

Each case runs ``manyquad.cli.main`` in-process (argparse's errors exit with 2 and two lines; the project's own
errors are printed in one line by the command line's error boundary, also with 2).
"""

from __future__ import annotations

import json
import re
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest
import torch

from manyquad.cli import main

ROOT = Path(__file__).resolve().parents[1]
POLICY = ROOT / "policies" / "cpu.pt"
A1_USD = ROOT / "assets_usd" / "a1.usda"
A1_SPEC = ROOT / "assets_usd" / "specs" / "a1.toml"


def _file(tmp: Path, name: str, data: bytes) -> Path:
    path = tmp / name
    path.write_bytes(data)
    return path


def _torch_file(tmp: Path, name: str, obj: object) -> Path:
    torch.save(obj, tmp / name)
    return tmp / name


def _truncated(tmp: Path) -> Path:
    return _file(tmp, "truncated.pt", POLICY.read_bytes()[:5000])


def _usd_without(tmp: Path, pattern: str, name: str) -> Path:
    """a1.usda with the prim block opened by the first line matching ``pattern`` removed."""
    lines = A1_USD.read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if re.search(pattern, line))
    indent = len(lines[start]) - len(lines[start].lstrip())
    end = start + 1
    while not (lines[end].strip() == "}" and len(lines[end]) - len(lines[end].lstrip()) == indent):
        end += 1
    path = tmp / name
    path.write_text("\n".join(lines[:start] + lines[end + 1 :]) + "\n")
    return path


def _spec_with(tmp: Path, old: str, new: str) -> Path:
    path = tmp / "a1.toml"
    text = A1_SPEC.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))
    return path


def _other_observation_size(tmp: Path) -> Path:
    """The cpu policy (55 observations: the heading) with its config saying the env has no heading (53)."""
    state = torch.load(POLICY, weights_only=False)
    state["infos"]["train_config"]["env"]["observe_heading"] = False
    path = tmp / "mismatch.pt"
    torch.save(state, path)
    return path


def _actor_changed(tmp: Path, key: str, value: torch.Tensor | None) -> Path:
    """The cpu policy with one actor weight replaced by ``value``, or removed (``None``)."""
    state = torch.load(POLICY, weights_only=False)
    if value is None:
        del state["actor_state_dict"][key]
    else:
        state["actor_state_dict"][key] = value
    name = "nobias.pt" if value is None else "nan.pt" if not torch.isfinite(value).all() else "wide.pt"
    return _torch_file(tmp, name, state)


def _run_without_checkpoint(tmp: Path) -> Path:
    run = tmp / "run"
    run.mkdir()
    shutil.copy(ROOT / "policies" / "cpu.config.json", run / "config.json")
    return run


def _run_with_checkpoint(tmp: Path) -> Path:
    run = _run_without_checkpoint(tmp)
    shutil.copy(POLICY, run / "model_10.pt")
    return run


def _run_with_config(tmp: Path, text: str) -> Path:
    run = _run_with_checkpoint(tmp)
    (run / "config.json").write_text(text)
    return run


def _a1_urdf(tmp: Path) -> Path:
    from robot_files import write_urdf

    from manyquad.robots.spec import load_spec

    return _file(tmp, "a1.urdf", write_urdf(load_spec(A1_SPEC)).encode())


def _mjcf_dir_with_timestep(tmp: Path, timestep: float) -> Path:
    """A folder with a1.xml exported for another physics step than the policy's."""
    from manyquad.sim.mjcf_export import export_mjcf

    folder = tmp / "mjcf"
    export_mjcf("a1", folder / "a1.xml", physics_dt=timestep)
    return folder


def _unwritable_folder(tmp: Path) -> Path:
    folder = tmp / "locked"
    folder.mkdir()
    folder.chmod(0o500)
    return folder


# name -> (argv given the tmp folder, a fragment the message must hold)
CASES: dict[str, tuple[Callable[[Path], list], str]] = {
    "play --seconds -5": (lambda t: ["play", "--checkpoint", POLICY, "--seconds", "-5"], "argument --seconds"),
    "play --seconds 0": (lambda t: ["play", "--checkpoint", POLICY, "--seconds", "0"], "argument --seconds"),
    "play --envs 0": (lambda t: ["play", "--checkpoint", POLICY, "--envs", "0"], "argument --envs"),
    "eval --seconds -5": (lambda t: ["eval", "--checkpoint", POLICY, "--seconds", "-5"], "argument --seconds"),
    "eval --warmup >= --seconds": (
        lambda t: ["eval", "--checkpoint", POLICY, "--seconds", "2", "--warmup", "2", "--out", t / "e"],
        "--warmup",
    ),
    "record --seconds 0": (
        lambda t: ["record", "--checkpoint", POLICY, "--robot", "a1", "--seconds", "0", "-o", t / "a.usda"],
        "argument --seconds",
    ),
    "robots check --seconds -2": (lambda t: ["robots", "check", A1_USD, "--seconds", "-2"], "argument --seconds"),
    "experiment payload --loads -5": (
        lambda t: ["experiment", "payload", "--checkpoint", POLICY, "--loads", "-5"],
        "argument --loads",
    ),
    "experiment terrain --roughness -0.01": (
        lambda t: ["experiment", "terrain", "--checkpoint", POLICY, "--roughness", "-0.01"],
        "argument --roughness",
    ),
    "experiment terrain --roughness 0.02,x": (
        lambda t: ["experiment", "terrain", "--checkpoint", POLICY, "--roughness", "0.02,x"],
        "argument --roughness",
    ),
    "experiment zero-shot: a robot file that does not exist": (
        lambda t: ["experiment", "zero-shot", "--checkpoint", POLICY, "--robots", t / "none.usda", "--seconds", "1"],
        "none.usda",
    ),
    "experiment payload --figure into a file": (
        lambda t: ["experiment", "payload", "--checkpoint", POLICY, "--figure", _file(t, "f", b"") / "p.png"],
        "--figure",
    ),
    "robot spec: a negative mass": (
        lambda t: ["robots", "author", _spec_with(t, "mass = 12.0", "mass = -12.0"), "-o", t / "a1.usda"],
        "a1.toml",
    ),
    "robot spec: not TOML": (
        lambda t: ["robots", "author", _spec_with(t, "mass = 12.0", "mass = = 12"), "-o", t / "a1.usda"],
        "a1.toml: <toml>",
    ),
    "robot spec: missing file": (lambda t: ["robots", "author", t / "nope.toml", "-o", t / "x.usda"], "nope.toml"),
    "robot USD: missing file": (lambda t: ["robots", "check", t / "nope.usda"], "nope.usda"),
    "robot USD: syntax error": (
        lambda t: ["robots", "check", _file(t, "bad.usda", b'#usda 1.0\n(\n def Xform "Robot" {\n')],
        "bad.usda",
    ),
    "robot USD: a joint missing": (
        lambda t: ["robots", "check", _usd_without(t, r'PhysicsRevoluteJoint "FL_knee"', "noknee.usda")],
        "noknee.usda",
    ),
    "robot USD: a foot sphere missing": (
        lambda t: ["robots", "check", _usd_without(t, r'def Sphere "foot"', "nofoot.usda")],
        "nofoot.usda",
    ),
    "checkpoint: truncated": (lambda t: ["play", "--checkpoint", _truncated(t)], "truncated.pt"),
    "checkpoint: random bytes": (
        lambda t: ["play", "--checkpoint", _file(t, "random.pt", bytes(range(256)) * 64)],
        "random.pt",
    ),
    "checkpoint: empty": (lambda t: ["play", "--checkpoint", _file(t, "empty.pt", b"")], "empty.pt"),
    "checkpoint: not a policy": (
        lambda t: ["export", "--checkpoint", _torch_file(t, "cfg.pt", {"iter": 3}), "-o", t / "x.onnx"],
        "cfg.pt: not a manyquad checkpoint",
    ),
    "checkpoint: another observation size": (
        lambda t: ["play", "--checkpoint", _other_observation_size(t), "--seconds", "0.1"],
        "trained on 55 observations",
    ),
    "checkpoint: missing": (lambda t: ["play", "--checkpoint", t / "nope.pt"], "nope.pt"),
    "resume: no checkpoint": (lambda t: ["train", "--resume", _run_without_checkpoint(t)], "no checkpoint"),
    "resume: no run folder": (lambda t: ["train", "--resume", t / "nothing"], "nothing"),
    "bench --envs -4": (lambda t: ["bench", "--envs", "-4"], "argument --envs"),
    "bench --steps 0": (lambda t: ["bench", "--steps", "0"], "argument --steps"),
    "--device cuda:0 without CUDA": (lambda t: ["bench", "--device", "cuda:0"], "argument --device"),
    "play --device foo": (lambda t: ["play", "--checkpoint", POLICY, "--device", "foo"], "argument --device"),
    "play --json under a file": (
        lambda t: ["play", "--checkpoint", POLICY, "--json", _file(t, "f", b"x") / "x.json"],
        "--json",
    ),
    "eval --out in a read-only folder": (
        lambda t: ["eval", "--checkpoint", POLICY, "--out", _unwritable_folder(t) / "eval"],
        "--out",
    ),
    "record with no output": (
        lambda t: ["record", "--checkpoint", POLICY, "--robot", "a1"],
        "give -o OUT.usda, --mp4 OUT.mp4",
    ),
    "record --mp4 not an mp4": (
        lambda t: ["record", "--checkpoint", POLICY, "--robots", "a1", "--mp4", t / "a.avi"],
        "must end in .mp4",
    ),
    "record -o under a file": (
        lambda t: ["record", "--checkpoint", POLICY, "--robot", "a1", "-o", _file(t, "f", b"x") / "a.usda"],
        "-o",
    ),
    "eval --out a file": (lambda t: ["eval", "--checkpoint", POLICY, "--out", _file(t, "f", b"x")], "--out"),
    "train --run-dir holding checkpoints": (
        lambda t: ["train", "--config", "experiments/quick", "--run-dir", _run_with_checkpoint(t)],
        "--resume",
    ),
    "export -o of another kind": (lambda t: ["export", "--checkpoint", POLICY, "-o", t / "x.txt"], "-o"),
    "train --config missing": (lambda t: ["train", "--config", "no_such_config"], "no_such_config"),
    "train --time-limit -1": (
        lambda t: ["train", "--config", "experiments/quick", "--time-limit", "-1"],
        "argument --time-limit",
    ),
    "play --robots unknown": (lambda t: ["play", "--checkpoint", POLICY, "--robots", "robodog"], "robodog"),
    "play --command two numbers": (lambda t: ["play", "--checkpoint", POLICY, "--command", "1,2"], "three numbers"),
    "play --command NaN": (lambda t: ["play", "--checkpoint", POLICY, "--command", "0,nan,0"], "vy in '0,nan,0'"),
    "play --command word": (lambda t: ["play", "--checkpoint", POLICY, "--command", "fast"], "argument --command"),
    "play --command, policy without commands": (
        lambda t: ["play", "--checkpoint", POLICY, "--command", "0.5,0,0"],
        "cpu.pt was trained without velocity commands",
    ),
    "play --command-file, negative duration": (
        lambda t: [
            "play",
            "--checkpoint",
            POLICY,
            "--command-file",
            _file(t, "seq.toml", b"[[segment]]\nduration = -2\n"),
        ],
        "seq.toml: segment[0].duration: must be > 0",
    ),
    "play --command-file missing": (
        lambda t: ["play", "--checkpoint", POLICY, "--command-file", t / "none.toml"],
        "none.toml: no such command file",
    ),
    "play --command and --command-file": (
        lambda t: ["play", "--checkpoint", POLICY, "--command", "zero", "--command-file", t / "x.toml"],
        "not allowed with",
    ),
    "play --phase-coupling negative": (
        lambda t: ["play", "--checkpoint", POLICY, "--robots", "a1", "--phase-coupling", "-1"],
        "CpgConfig.phase_coupling must be finite and >= 0 rad/s",
    ),
    "play --coupling-gait unknown": (
        lambda t: [
            "play",
            "--checkpoint",
            POLICY,
            "--robots",
            "a1",
            "--phase-coupling",
            "2",
            "--coupling-gait",
            "amble",
        ],
        "CpgConfig.coupling_gait must be one of trot, pace, bound, pronk, walk, got 'amble'",
    ),
    "play --coupling-gait alone": (
        lambda t: ["play", "--checkpoint", POLICY, "--coupling-gait", "pace"],
        "--coupling-gait needs --phase-coupling W",
    ),
    "play --phase-coupling, commanded policy": (
        lambda t: ["play", "--checkpoint", ROOT / "policies" / "velocity.pt", "--phase-coupling", "2"],
        "--phase-coupling and --coupling-gait are for policies without velocity commands",
    ),
    "play --figure, policy without commands": (
        lambda t: ["play", "--checkpoint", POLICY, "--figure", t / "f.png"],
        "takes no commands",
    ),
}

EXIT_2: dict[str, tuple[Callable[[Path], list], str]] = {
    "curves -o not a figure": (lambda t: ["curves", t / "run", "-o", t / "out.txt"], "argument -o/--out"),
    "curves -o a folder": (lambda t: ["curves", t / "run", "-o", t], "is a folder"),
    "play --figure not a figure": (
        lambda t: ["play", "--checkpoint", ROOT / "policies" / "velocity.pt", "--figure", t / "out.txt"],
        "argument --figure",
    ),
    "experiment payload --figure not a figure": (
        lambda t: ["experiment", "payload", "--checkpoint", POLICY, "--figure", t / "out.txt"],
        "argument --figure",
    ),
    "experiment terrain --figure a folder": (
        lambda t: ["experiment", "terrain", "--checkpoint", POLICY, "--figure", t],
        "is a folder",
    ),
    "experiment open-loop --figure not a figure": (
        lambda t: ["experiment", "open-loop", "--config", "cpu", "--figure", t / "out.txt"],
        "argument --figure",
    ),
    "play --json in /proc": (lambda t: ["play", "--checkpoint", POLICY, "--json", "/proc/x.json"], "--json"),
    "eval --out in /proc": (lambda t: ["eval", "--checkpoint", POLICY, "--out", "/proc/d"], "--out"),
    "export -o in /proc": (lambda t: ["export", "--checkpoint", POLICY, "-o", "/proc/x.onnx"], "-o"),
    "export --mjcf in /proc": (lambda t: ["export", "--mjcf", "/proc/d", "--robots", "a1"], "--mjcf"),
    "curves --json in /proc": (
        lambda t: ["curves", t / "run", "-o", t / "c.png", "--json", "/proc/c.json"],
        "--json",
    ),
    "bench --config missing": (lambda t: ["bench", "--config", "no_such"], "no_such"),
    "bench --train --config missing": (lambda t: ["bench", "--train", "--config", "no_such"], "no_such"),
    "train --env-factory not importable": (
        lambda t: ["train", "--config", "experiments/quick", "--env-factory", "no.such:thing", "--run-dir", t / "r"],
        "argument --env-factory: no.such:thing",
    ),
    "train --env-factory no such callable": (
        lambda t: [
            "train",
            "--config",
            "experiments/quick",
            "--env-factory",
            "manyquad.envs:Nothing",
            "--run-dir",
            t / "r",
        ],
        "argument --env-factory",
    ),
    "play --env-factory not importable": (
        lambda t: ["play", "--checkpoint", POLICY, "--env-factory", "no.such:thing"],
        "argument --env-factory",
    ),
    "resume: config.json not JSON": (
        lambda t: ["train", "--resume", _run_with_config(t, "{not json")],
        "config.json: not valid JSON",
    ),
    "robots import --usd in /proc": (
        lambda t: ["robots", "import", _a1_urdf(t), "-o", t / "a1.toml", "--usd", "/proc/x.usda"],
        "--usd /proc/x.usda",
    ),
    "checkpoint: an actor weight missing (play)": (
        lambda t: ["play", "--checkpoint", _actor_changed(t, "mlp.6.bias", None)],
        "nobias.pt: actor_state_dict has no mlp.6.bias",
    ),
    "checkpoint: actor inputs against its sizes (export)": (
        lambda t: [
            "export",
            "--checkpoint",
            _actor_changed(t, "mlp.0.weight", torch.zeros(512, 64)),
            "-o",
            t / "x.onnx",
        ],
        "wide.pt: actor_state_dict mlp.0.weight is (512, 64)",
    ),
    "checkpoint: non-finite weights (eval)": (
        lambda t: [
            "eval",
            "--checkpoint",
            _actor_changed(t, "mlp.4.bias", torch.full((128,), float("nan"))),
            "--out",
            t / "e",
        ],
        "nan.pt: actor_state_dict mlp.4.bias holds non-finite values",
    ),
    "checkpoint: non-finite weights (record)": (
        lambda t: [
            "record",
            "--checkpoint",
            _actor_changed(t, "mlp.4.bias", torch.full((128,), float("inf"))),
            "--robot",
            "a1",
            "-o",
            t / "a.usda",
        ],
        "nan.pt: actor_state_dict mlp.4.bias holds non-finite values",
    ),
    "checkpoint: an actor weight missing (sim2sim)": (
        lambda t: [
            "sim2sim",
            "--checkpoint",
            _actor_changed(t, "mlp.6.bias", None),
            "--robots",
            "a1",
            "--seconds",
            "1",
        ],
        "nobias.pt: actor_state_dict has no mlp.6.bias",
    ),
    "experiment payload --loads above 10 masses": (
        lambda t: ["experiment", "payload", "--checkpoint", POLICY, "--loads", "0,1e9", "--json", t / "p.json"],
        "--loads 0,1e+09: 1e+09 kg is more than 10 times a1's mass",
    ),
    "record --fps not dividing the control rate": (
        lambda t: ["record", "--checkpoint", POLICY, "--robot", "a1", "-o", t / "a.usda", "--fps", "7"],
        "--fps 7: a USD animation's rate must divide the control rate 100 Hz",
    ),
    "train --init-from a policy of other sizes": (
        lambda t: ["train", "--config", "experiments/quick", "--init-from", "velocity", "--run-dir", t / "r"],
        "velocity.pt: trained on 64 observations and 16 actions, this env gives 55 and 8",
    ),
    "sim2sim --mjcf-dir of another timestep": (
        lambda t: [
            "sim2sim",
            "--checkpoint",
            POLICY,
            "--robots",
            "a1",
            "--seconds",
            "1",
            "--mjcf-dir",
            _mjcf_dir_with_timestep(t, 0.002),
        ],
        "timestep 0.002 s, the policy's physics step is 0.001 s",
    ),
    "sim2sim --perturb of no term": (
        lambda t: ["sim2sim", "--checkpoint", POLICY, "--robots", "a1", "--perturb", "frction=0.6"],
        "argument --perturb: no perturbation 'frction' (terms: friction,",
    ),
    "sim2sim --perturb of a range upside down": (
        lambda t: ["sim2sim", "--checkpoint", POLICY, "--robots", "a1", "--perturb", "friction=[1.2,0.4]"],
        "argument --perturb: 'friction=[1.2,0.4]': PerturbationConfig.friction must be a range [lo, hi]",
    ),
    "sim2sim --perturb of a latency longer than the ring": (
        lambda t: ["sim2sim", "--checkpoint", POLICY, "--robots", "a1", "--perturb", "action_latency_steps=9"],
        "action_latency_steps must be a range [lo, hi] with 0 <= lo <= hi <= 4, got [9, 9]",
    ),
    "sim2sim --perturb of noise on no block": (
        lambda t: ["sim2sim", "--onnx", t / "p.onnx", "--perturb", "observation_noise.gyro=0.1"],
        "observation_noise: no observation block 'gyro'",
    ),
    "sim2sim --perturb without a value": (
        lambda t: ["sim2sim", "--checkpoint", POLICY, "--perturb", "friction", "--json", t / "s.json"],
        "argument --perturb: 'friction': expected NAME=VALUE",
    ),
    "experiment open-loop --levels 1": (
        lambda t: ["experiment", "open-loop", "--config", "cpu", "--levels", "1"],
        "argument --levels: must be an integer >= 2",
    ),
    "experiment robustness --sweeps unknown": (
        lambda t: ["experiment", "robustness", "--checkpoint", POLICY, "--sweeps", "push,wind"],
        "--sweeps push,wind: no sweep 'wind'",
    ),
}
"""Cases added with the rule in full: exit status 2 exactly, and nothing written under the tmp folder."""
CASES.update(EXIT_2)


def _files(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` with its content, and every folder (as ``b"<dir>"``)."""
    return {
        str(p.relative_to(folder)): b"<dir>" if p.is_dir() else p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if not p.is_symlink()
    }


def _run(argv: list, capsys) -> tuple[int, str]:
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:  # argparse, and the commands' own SystemExit messages
        code = exc.code if isinstance(exc.code, int) else 1
        if isinstance(exc.code, str):
            print(exc.code, file=__import__("sys").stderr)
    captured = capsys.readouterr()
    return code, captured.err + captured.out


@pytest.mark.parametrize("case", CASES)
def test_bad_input_gets_a_short_message_and_a_non_zero_exit(case, tmp_path, capsys):
    if case == "eval --out in a read-only folder" and _root():
        pytest.skip("root writes into read-only folders")
    argv, fragment = CASES[case]
    args = argv(tmp_path)
    before = _files(tmp_path)
    code, output = _run(args, capsys)
    assert code == 2, output
    assert _files(tmp_path) == before, "a refused command wrote"
    assert "Traceback" not in output, output
    lines = [line for line in output.splitlines() if line.strip() and not line.startswith("Warp CUDA warning")]
    message = [line for line in lines if not line.startswith(("usage:", " "))]
    assert 1 <= len(message) <= 2, output
    assert fragment in output, output


def _root() -> bool:
    import os

    return os.geteuid() == 0


def test_debug_shows_the_traceback(tmp_path):
    from manyquad.robots.usd_reader import RobotUsdError

    with pytest.raises(RobotUsdError, match="no such robot USD file"):
        main(["--debug", "robots", "check", str(tmp_path / "nope.usda")])


def test_a_failed_command_overwrites_nothing(tmp_path, capsys):
    out = _file(tmp_path, "x.onnx", b"keep")
    code, _ = _run(["export", "--checkpoint", _truncated(tmp_path), "-o", out], capsys)
    assert code != 0 and out.read_bytes() == b"keep"
    usda = _file(tmp_path, "a1.usda", b"keep")
    code, _ = _run(["robots", "author", _spec_with(tmp_path, "mass = 12.0", "mass = -1.0"), "-o", usda], capsys)
    assert code != 0 and usda.read_bytes() == b"keep"


def test_resume_skips_a_damaged_latest_checkpoint(tmp_path, capsys):
    from manyquad.training.train import resumable_checkpoint

    run = _run_without_checkpoint(tmp_path)
    shutil.copy(POLICY, run / "model_10.pt")
    (run / "model_20.pt").write_bytes(POLICY.read_bytes()[:3000])
    (run / "checkpoint_latest.json").write_text(json.dumps({"checkpoint": "model_20.pt", "iteration": 20}))
    path, state = resumable_checkpoint(run)
    assert path == run / "model_10.pt" and "actor_state_dict" in state
    assert "skipped model_20.pt" in capsys.readouterr().out


def test_the_writability_checks_make_a_file_but_leave_nothing(tmp_path):
    from manyquad.cli.args import check_writable_dir, check_writable_file
    from manyquad.errors import ManyquadError

    check_writable_dir(tmp_path / "a" / "b", "--out")
    check_writable_file(tmp_path / "c" / "x.json", "--json")
    kept = _file(tmp_path, "kept.json", b"keep")
    check_writable_file(kept, "--json")
    assert _files(tmp_path) == {"kept.json": b"keep"}
    with pytest.raises(ManyquadError, match=r"^--json /proc/x\.json: its folder /proc"):
        check_writable_file(Path("/proc/x.json"), "--json")


def test_a_command_outside_the_trained_ranges_is_played_with_a_warning(capsys):
    argv = ["play", "--checkpoint", ROOT / "policies" / "velocity.pt", "--command", "3,0,0", "--seconds", "0.1"]
    code = main([str(a) for a in [*argv, "--robots", "a1", "--envs", "1"]])
    captured = capsys.readouterr()
    warnings = [line for line in captured.err.splitlines() if line.startswith("warning:")]
    assert code == 0 and len(warnings) == 1, captured.err
    assert "vx 3 outside [-1, 1.5]" in warnings[0] and "command (3, 0, 0)" in captured.out


def test_a_command_inside_the_trained_ranges_has_no_warning():
    from manyquad.evaluation.play import untrained_command_warning
    from manyquad.policy.policy_file import load_policy_checkpoint

    cfg = load_policy_checkpoint(ROOT / "policies" / "velocity.pt", "cpu")[1]
    assert untrained_command_warning([(0.5, -0.5, 1.0)], cfg) is None
    assert "wz -2 outside [-1, 1]" in (untrained_command_warning([(0.0, 0.0, -2.0)], cfg) or "")


def test_a_command_file_with_a_segment_outside_the_trained_ranges_is_played_with_a_warning(tmp_path, capsys):
    sequence = _file(
        tmp_path,
        "seq.toml",
        b"[[segment]]\nduration = 0.05\nvx = 0.5\n[[segment]]\nduration = 0.05\nvy = 0.9\n",
    )
    argv = ["play", "--checkpoint", ROOT / "policies" / "velocity.pt", "--command-file", sequence]
    code = main([str(a) for a in [*argv, "--robots", "a1", "--envs", "1"]])
    captured = capsys.readouterr()
    warnings = [line for line in captured.err.splitlines() if line.startswith("warning:")]
    assert code == 0 and len(warnings) == 1, captured.err
    assert "segment 2 0,0.9,0: vy 0.9 outside [-0.5, 0.5]" in warnings[0] and "segment 1" not in warnings[0]


def test_a_start_policy_of_other_layers_is_refused_naming_the_config_field():
    from manyquad.errors import CheckpointError
    from manyquad.policy.config import load_config, resolve_config_path
    from manyquad.policy.policy_file import check_networks_fit
    from manyquad.training.rsl_rl_cfg import rsl_rl_train_cfg

    infos = torch.load(POLICY, weights_only=False)["infos"]
    cfg = load_config(resolve_config_path("cpu"))
    check_networks_fit(infos, rsl_rl_train_cfg(cfg), "cpu.pt")  # its own config: fits
    cfg.policy.critic_hidden_dims = [64, 64]
    with pytest.raises(CheckpointError, match=r"^cpu\.pt: its critic has hidden_dims \[512, 256, 128\], .*\[64, 64\]"):
        check_networks_fit(infos, rsl_rl_train_cfg(cfg), "cpu.pt")
