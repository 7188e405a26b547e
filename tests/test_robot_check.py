"""``quad-jax robot check`` (quad_jax.jobs.robot_check): report, picture, CLI and errors."""

from __future__ import annotations

import json

import pytest

from quad_jax.jobs import robot_check
from quad_jax.opt import start_gait
from quad_jax.robot import loader, standing
from quad_jax.cli import main
from quad_jax.robot.loader import load_robot

from conftest import DIVERGING_PLANAR


@pytest.fixture(scope="module")
def go1_report():
    return robot_check.check_robot(load_robot("go1"), timing=False)


def test_report_states_mapping_geometry_check_stand_gains_and_speed(go1_report):
    r = go1_report
    assert r["legs"]["FL"]["joints"] == ["FL_hip_joint", "FL_thigh_joint", "FL_calf_joint"]
    assert r["legs"]["FL"]["joint_sign"] == [1, 1, 1]
    assert r["geometry"]["l1_m"] == pytest.approx([0.213] * 4)
    assert r["legs"]["RL"]["knee"] == "backward" and r["legs"]["RL"]["depth_offset_m"] == 0.0
    assert r["kinematic_check"]["max_error_m"] < 1e-6
    assert r["stand_test"]["finite"] and 0 < r["stand_test"]["sag_m"] < 0.03
    assert 0 < r["stand_test"]["torque_share_of_limit"] < 1
    assert r["gains"]["kp"] == [80.0] * 12 and len(r["gains"]["suggested_kd"]) == 12
    assert r["suggested_speed_m_s"] == 0.75 and r["mjx_steps_per_s"] is None
    text = robot_check.format_report(r)
    assert not r["trot_test"]["diverged"] and r["trot_test"]["timestep_s"] == 0.004
    for part in ("kinematic check", "stand test (2 s)", "trot test (2 s, the starting trot): "
                 "stable", "suggested kp", "0.75 m/s"):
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


def test_standing_problem_names_height_or_tilt():
    robot = load_robot("go1")
    nominal = robot.spec.nominal_base_height
    assert standing.standing_problem(robot, 0.95 * nominal, 0.999, 2.0) is None
    low = standing.standing_problem(robot, 0.5 * nominal, 0.999, 2.0)
    assert "does not stand" in low and "50% of its nominal" in low and "pd_gains" in low
    flipped = standing.standing_problem(robot, nominal, -0.6, 2.0)
    assert "tilt cos = -0.60" in flipped
    assert "not finite" in standing.standing_problem(robot, float("nan"), 1.0, 2.0)


def test_cli_robot_that_cannot_stand_prints_the_report_and_exits_2(capsys, planar_spec):
    spec = planar_spec(pd_gains={"kp": 0.5, "kd": 0.05})
    assert main(["robot", "check", str(spec), "--no-timing"]) == 2
    out = capsys.readouterr().out
    assert "stand test (2 s)" in out and "-- FAILED" in out
    assert out.strip().splitlines()[-1].startswith("error: robot 'planar' does not stand")


def test_a_robot_that_needs_a_longer_line_search_to_stand_gets_it(monkeypatch, planar_spec):
    real = standing.stand_test

    def stands_from_ten(robot, seconds=standing.STAND_SECONDS):
        result = real(robot, seconds)
        if robot.mj_model.opt.ls_iterations < 10:
            result["problem"] = "does not stand"
        return result

    monkeypatch.setattr(loader, "stand_test", stands_from_ten)
    spec = planar_spec(timestep=0.002)  # a change the preparation makes
    robot = load_robot(spec)
    assert (robot.mj_model.opt.iterations, robot.mj_model.opt.ls_iterations) == (1, 10)
    assert robot.prepared == ("timestep 0.004 -> 0.002 s",
                              "solver ls_iterations 5 -> 10 (with 5 the robot does not stand "
                              "still)")

    monkeypatch.setattr(loader, "stand_test", lambda robot, seconds=2.0: {"problem": "no"})
    never = load_robot(spec)
    assert never.mj_model.opt.ls_iterations == 5 and len(never.prepared) == 1
    assert load_robot("planar").prepared == ()  # MJX-ready as written: not stand-tested here


def _planar_at_2ms(tmp_path, planar_spec):
    """A planar spec whose MJCF asks for 2 ms steps (a change the preparation makes)."""
    from quad_jax.robot.loader import builtin_spec_path

    xml = builtin_spec_path("planar").parent / "planar.xml"
    copy = tmp_path / "planar_2ms.xml"
    copy.write_text(xml.read_text().replace('timestep="0.004"', 'timestep="0.002"', 1))
    return planar_spec(mjcf=str(copy), timestep=None)


def test_a_robot_whose_trot_diverges_gets_a_shorter_timestep(monkeypatch, tmp_path, planar_spec):
    real = start_gait.trot_test

    def diverges_above_3ms(robot, seconds=start_gait.TROT_SECONDS):
        result = real(robot, 0.1)
        result["diverged"] = robot.mj_model.opt.timestep > 0.003
        return result

    monkeypatch.setattr(start_gait, "trot_test", diverges_above_3ms)
    spec = _planar_at_2ms(tmp_path, planar_spec)
    robot = start_gait.with_stable_timestep(load_robot(spec))
    assert robot.mj_model.opt.timestep == robot.spec.timestep == 0.003
    assert robot.prepared[-1] == ("timestep 0.002 -> 0.003 s (at 0.004 s the starting trot "
                                  "diverges with one solver iteration)")
    assert sum(c.startswith("timestep ") for c in robot.prepared) == 1
    assert start_gait.with_stable_timestep(robot) is robot  # checked once
    assert load_robot(spec).spec.timestep == 0.004  # loading alone simulates no gait

    monkeypatch.setattr(start_gait, "trot_test", lambda robot, seconds=2.0: {"diverged": True})
    never = start_gait.with_stable_timestep(load_robot(spec))
    assert never.spec.timestep == 0.004 and "diverges at every timestep" in never.notes[-1]
    given = start_gait.with_stable_timestep(load_robot(planar_spec(mjcf=str(tmp_path / "planar_2ms.xml"),
                                    timestep=0.004)))
    assert given.spec.timestep == 0.004 and not given.notes  # a timestep the spec gives stays


def test_trot_test_tells_a_diverging_physics_from_a_stable_one(planar_spec):
    stable = start_gait.trot_test(load_robot("go1"), seconds=0.5)
    assert not stable["diverged"] and stable["timestep_s"] == 0.004
    stiff = load_robot(planar_spec(**DIVERGING_PLANAR))
    assert start_gait.trot_test(stiff, seconds=0.5)["diverged"]
    assert "DIVERGES" in robot_check._trot_line({**stable, "diverged": True})


def test_a_model_without_any_torque_limit_asks_for_torque_limits(tmp_path, capsys, planar_spec):
    from quad_jax.robot.loader import builtin_spec_path

    xml = builtin_spec_path("planar").parent / "planar.xml"
    copy = tmp_path / "unlimited.xml"
    copy.write_text(xml.read_text().replace('<motor ctrllimited="true" ctrlrange="-60 60"/>',
                                            '<motor ctrllimited="false"/>', 1))
    spec = planar_spec(mjcf=str(copy), torque_limits=None)
    assert main(["robot", "check", str(spec), "--no-timing"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "weak.yaml: torque_limits: not given" in err[0]
    assert "FR_hip" in err[0] and "give torque_limits in the spec" in err[0]
