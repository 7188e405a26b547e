"""``quad-jax robot check`` (quad_jax.robot_check): report, picture, CLI and errors."""

from __future__ import annotations

import json

import pytest

from quad_jax import robot_check
from quad_jax.cli import main
from quad_jax.robot import load_robot


@pytest.fixture(scope="module")
def go1_report():
    return robot_check.check_robot(load_robot("go1"), timing=False)


def test_report_states_mapping_geometry_check_stand_gains_and_speed(go1_report):
    r = go1_report
    assert r["legs"]["FL"]["joints"] == ["FL_hip_joint", "FL_thigh_joint", "FL_calf_joint"]
    assert r["legs"]["FL"]["joint_sign"] == [1, 1, 1]
    assert r["geometry"]["l1_m"] == pytest.approx(0.213)
    assert r["kinematic_check"]["max_error_m"] < 1e-6
    assert r["stand_test"]["finite"] and 0 < r["stand_test"]["sag_m"] < 0.03
    assert 0 < r["stand_test"]["torque_share_of_limit"] < 1
    assert r["gains"]["kp"] == [80.0] * 12 and len(r["gains"]["suggested_kd"]) == 12
    assert r["suggested_speed_m_s"] == 0.75 and r["mjx_steps_per_s"] is None
    text = robot_check.format_report(r)
    for part in ("kinematic check", "stand test (2 s)", "suggested kp", "0.75 m/s"):
        assert part in text


def test_mjx_timing_counts_steps():
    assert robot_check.mjx_steps_per_second(load_robot("planar"), steps=2, repeats=1) > 0


def test_cli_writes_json_and_picture(tmp_path, capsys):
    out = tmp_path / "check"
    assert main(["robot", "check", "planar", "--no-timing", "--out", str(out)]) == 0
    report = json.loads((out / "robot_check.json").read_text())
    assert report["robot"] == "planar" and report["geometry"]["abduction_offset_m"] is None
    assert (out / "robot_check.png").stat().st_size > 10_000
    assert "suggested commanded speed: 1 m/s" in capsys.readouterr().out


def test_cli_bad_spec_is_one_line_exit_2(tmp_path, capsys):
    spec = tmp_path / "bad.yaml"
    spec.write_text("mjcf: nowhere.xml\nlegs: {}\n")
    assert main(["robot", "check", str(spec), "--no-timing"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.yaml" in err[0] and "legs" in err[0]
