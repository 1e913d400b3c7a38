"""A policy trained with ``[env] pd_gain_scale`` records the factors in its ONNX file, and sim2sim's native MuJoCo
loop, given only that file, drives the robot with the gains the policy was trained with.

- the metadata round trip on random factors; a bad recorded factor is refused naming the key and the file;
- ``manyquad export`` of the smooth policy records ``laikago = 2.0`` (and Aliengo's), which the deployment controller
  reports and ``onnx_pd_gain_scale`` reads;
- physical: that file alone walks Laikago in native MuJoCo (measured 1.10 m/s over 3 s); with the factor stripped
  from the file (Table I's gains) it goes backward (-0.39 m/s): the factor reaches the joint PD.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import onnx
import pytest
from evaluation_helpers import run_cli

from manyquad.errors import ManyquadError
from manyquad.evaluation.sim2sim import onnx_pd_gain_scale, sim2sim
from manyquad.policy.deploy import (
    PD_GAIN_SCALE_METADATA,
    DeploymentController,
    pd_gain_scale_from_metadata,
    pd_gain_scale_metadata,
)
from manyquad.robots.usd_reader import load_robot_usd, robot_usd_path

ROOT = Path(__file__).resolve().parents[2]
GAINS_POLICY = ROOT / "policies" / "smooth.pt"
SECONDS = 3.0


@pytest.fixture(scope="module")
def gains_onnx(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("onnx") / "gains.onnx"
    run_cli(["export", "--checkpoint", GAINS_POLICY, "-o", path])
    return path


def _without_gain_scale(path: Path, out: Path) -> Path:
    model = onnx.load(str(path))
    kept = [p for p in model.metadata_props if not p.key.startswith(PD_GAIN_SCALE_METADATA)]
    del model.metadata_props[:]
    model.metadata_props.extend(kept)
    onnx.save(model, str(out))
    return out


def test_gain_scale_metadata_round_trips_random_factors():
    rng = np.random.default_rng()
    scale = {name: float(rng.uniform(0.1, 5.0)) for name in ("a1", "laikago", "dog3")}
    recorded = pd_gain_scale_metadata(scale)
    assert set(recorded) == {PD_GAIN_SCALE_METADATA + name for name in scale}
    assert pd_gain_scale_from_metadata({**recorded, "manyquad.cpg.phase_coupling": "4.0"}) == scale
    assert pd_gain_scale_metadata({}) == {}


@pytest.mark.parametrize("text", ["0.0", "-2", "nan", "inf", "double"])
def test_a_bad_recorded_factor_is_refused_naming_the_key_and_file(text):
    key = PD_GAIN_SCALE_METADATA + "laikago"
    message = f"policy.onnx: {key} must be a finite positive number, got '{text}'"
    with pytest.raises(ValueError, match=re.escape(message)):
        pd_gain_scale_from_metadata({key: text}, source="policy.onnx")


def test_export_records_the_gain_scale_and_the_controller_reports_it(gains_onnx, tmp_path):
    metadata = {p.key: p.value for p in onnx.load(str(gains_onnx)).metadata_props}
    assert metadata[PD_GAIN_SCALE_METADATA + "laikago"] == "2.0"
    assert onnx_pd_gain_scale(gains_onnx) == {"laikago": 2.0, "aliengo": 2.0}
    asset = load_robot_usd(robot_usd_path("laikago"))
    assert DeploymentController(asset.params, asset.geometry, gains_onnx).pd_gain_scale == {
        "laikago": 2.0,
        "aliengo": 2.0,
    }
    stripped = _without_gain_scale(gains_onnx, tmp_path / "stripped.onnx")
    assert onnx_pd_gain_scale(stripped) == {}


def test_a_bad_factor_in_the_file_stops_sim2sim_naming_the_file(gains_onnx, tmp_path):
    model = onnx.load(str(gains_onnx))
    onnx.helper.set_model_props(model, {PD_GAIN_SCALE_METADATA + "laikago": "-1.0"})
    bad = tmp_path / "bad.onnx"
    onnx.save(model, str(bad))
    message = "bad.onnx: manyquad.pd_gain_scale.laikago must be a finite positive number, got '-1.0'"
    with pytest.raises(ManyquadError, match=re.escape(message)):
        sim2sim(["laikago"], onnx=bad, seconds=0.1)


def test_the_onnx_file_alone_walks_laikago_in_native_mujoco_at_its_trained_gains(gains_onnx, tmp_path):
    (trained,) = sim2sim(["laikago"], onnx=gains_onnx, seconds=SECONDS)
    stripped = _without_gain_scale(gains_onnx, tmp_path / "stripped.onnx")
    (table,) = sim2sim(["laikago"], onnx=stripped, seconds=SECONDS)
    v_trained, v_table = trained["native"]["forward_velocity"], table["native"]["forward_velocity"]
    print(f"laikago, native MuJoCo, {SECONDS:g} s: {v_trained:.2f} m/s at the recorded gains, {v_table:.2f} without")
    assert trained["native"]["falls"] == 0
    assert v_trained > 1.0
    assert v_table < 0.6 * v_trained
