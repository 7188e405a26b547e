"""Legs that differ: per-leg geometry in the planner, loading asymmetric robots, feet named
by sites alone, and knee directions from the spec or the joint ranges."""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
import yaml

from quad_jax.gait import kinematics
from quad_jax.gait.planner import GaitParams, LegGeometry, joint_target_series, joint_targets
from quad_jax.robot.loader import LEG_NAMES, RobotSpecError, load_robot
from quad_jax.robot.standing import stand_test

HERE = Path(__file__).resolve().parent
ASYMMETRIC = HERE / "robots" / "asymmetric.yaml"
GO1_XML = HERE.parent / "quad_jax" / "robot" / "models" / "go1.xml"
MENAGERIE = HERE.parents[1] / "shared" / "fixtures" / "menagerie"

L1 = (0.18, 0.18, 0.225, 0.225)
L2 = (0.17, 0.18, 0.23, 0.225)
ABDUCTION = (0.065, 0.06, 0.075, 0.08)
DEPTH = (0.0, 0.01, -0.02, 0.005)
TIMES = jnp.linspace(0.0, 0.8, 17)


def _spatial(**changes) -> LegGeometry:
    values = dict(l1=L1, l2=L2, abduction_offset=ABDUCTION, pitch_axis=(1, 1, 1, 1),
                  knee_sign=(-1, -1, 1, 1), depth_offset=DEPTH)
    return LegGeometry(**{**values, **changes})


def _one_leg(geometry: LegGeometry, leg: int) -> LegGeometry:
    """The geometry whose four legs are all ``leg`` of ``geometry``."""
    def same(name):
        return geometry.per_leg(name)[leg]

    return LegGeometry(same("l1"), same("l2"),
                       None if geometry.abduction_offset is None else same("abduction_offset"),
                       (geometry.pitch_axis[leg],) * 4, (geometry.knee_sign[leg],) * 4,
                       depth_offset=(same("depth_offset"),) * 4)


@pytest.mark.parametrize("spatial", [False, True], ids=["planar", "spatial"])
def test_each_leg_follows_its_own_geometry(spatial):
    geometry = _spatial() if spatial else _spatial(abduction_offset=None, pitch_axis=(-1,) * 4,
                                                   knee_sign=(-1,) * 4)
    params = GaitParams.from_gait("trot", step_time=0.4, step_length=0.12, step_height=0.05,
                                  z_base=0.28)
    series = np.asarray(jax.jit(joint_target_series, static_argnums=2)(params, TIMES, geometry))
    pointwise = np.asarray(jax.vmap(joint_targets, (None, 0, None))(params, TIMES, geometry))
    np.testing.assert_allclose(series, np.moveaxis(pointwise, 0, -1), atol=1e-6)
    for leg in range(4):
        alone = np.asarray(joint_target_series(params, TIMES, _one_leg(geometry, leg)))
        np.testing.assert_allclose(series[leg], alone[leg], atol=1e-6)


def test_per_leg_targets_reach_the_planned_feet_at_each_legs_depth():
    geometry = _spatial()
    params = GaitParams.from_gait("trot", step_time=0.4, step_length=0.1, step_height=0.04,
                                  z_base=0.28)
    q = np.asarray(joint_targets(params, 0.05, geometry))  # FR, RL in stance, the others swing
    sides = geometry.side_offsets()
    for leg in (0, 3):
        foot = kinematics.spatial_forward_kinematics(q[leg], L1[leg], L2[leg], sides[leg], 1)
        assert float(foot[2]) == pytest.approx(0.28 + DEPTH[leg], abs=1e-5)
        assert float(foot[1]) == pytest.approx(sides[leg], abs=1e-5)


def test_a_geometry_states_one_value_or_four():
    with pytest.raises(ValueError, match=r"LegGeometry.l1 must be one number or 4"):
        LegGeometry(l1=(0.2, 0.2))
    assert LegGeometry(l1=0.2).per_leg("l1") == (0.2,) * 4
    assert _spatial().side_offsets() == (-0.065, 0.06, -0.075, 0.08)


@pytest.fixture(scope="module")
def asymmetric():
    return load_robot(ASYMMETRIC)


def test_an_asymmetric_robot_loads_from_names_only_and_stands(asymmetric):
    s = asymmetric.spec
    assert s.l1 == pytest.approx((0.18, 0.18, 0.225, 0.225))
    assert s.l2 == pytest.approx((0.18, 0.18, 0.225, 0.225))
    assert s.abduction_offset == pytest.approx((0.065, 0.065, 0.075, 0.075))
    assert s.knee_sign == (-1, -1, 1, 1)  # front knees point backward, hind knees forward
    assert s.joint_names[:3] == ("fr_abd", "fr_hip", "fr_knee")  # declared RL, FR, RR, FL
    assert asymmetric.fk_error < 1e-6
    knees = np.asarray(s.nominal_joint_angles)[2::3]
    assert np.all(knees[:2] < 0) and np.all(knees[2:] > 0)
    assert stand_test(asymmetric)["problem"] is None
    geometry = s.leg_geometry()
    assert geometry.l1 == s.l1 and geometry.knee_sign == (-1, -1, 1, 1)


def _go1_variant(tmp_path, edit, legs_extra=None, spec_extra=None):
    mj = mujoco.MjSpec.from_file(str(GO1_XML))
    edit(mj)
    xml = tmp_path / "variant.xml"
    xml.write_text(mj.to_xml())
    legs = {leg: {"joints": [f"{leg}_hip_joint", f"{leg}_thigh_joint", f"{leg}_calf_joint"],
                  "foot_geom": f"{leg}_foot", **(legs_extra or {}).get(leg, {})}
            for leg in LEG_NAMES}
    path = tmp_path / "variant.yaml"
    path.write_text(yaml.safe_dump({"mjcf": xml.name, "legs": legs, **(spec_extra or {})}))
    return path


def _left_feet_out(mj, by=0.003):
    for leg in ("FL", "RL"):
        body = mj.body(f"{leg}_thigh")
        body.pos = [body.pos[0], body.pos[1] + by, body.pos[2]]


def test_a_vendor_model_with_slightly_unequal_legs_loads(tmp_path):
    robot = load_robot(_go1_variant(tmp_path, _left_feet_out))
    assert robot.spec.abduction_offset == pytest.approx((0.08, 0.083, 0.08, 0.083))
    assert robot.fk_error < 1e-6
    assert robot.spec.leg_geometry().abduction_offset == pytest.approx((0.08, 0.083, 0.08, 0.083))


def test_leg_geometry_in_the_spec_may_be_one_value_or_four(tmp_path):
    four = {"leg_geometry": {"abduction_offset": [0.08, 0.083, 0.08, 0.083]}}
    assert load_robot(_go1_variant(tmp_path, _left_feet_out, spec_extra=four)).fk_error < 1e-6
    one = {"leg_geometry": {"abduction_offset": 0.08}}
    with pytest.raises(RobotSpecError, match=r"leg_geometry\.abduction_offset: value 0\.08 for "
                                             r"FL but the MJCF gives 0\.0830 m"):
        load_robot(_go1_variant(tmp_path, _left_feet_out, spec_extra=one))
    three = {"leg_geometry": {"l1": [0.213, 0.213, 0.213]}}
    with pytest.raises(RobotSpecError, match=r"leg_geometry\.l1: expected one number"):
        load_robot(_go1_variant(tmp_path, lambda mj: None, spec_extra=three))


def _no_home(mj):
    mj.key("home").name = "crouch"  # not a default stance keyframe
    for leg in LEG_NAMES:
        mj.joint(f"{leg}_calf_joint").range = [-2.8, 2.8]  # either bend fits
        mj.joint(f"{leg}_thigh_joint").range = [-4.5, 4.5]


def test_the_spec_says_where_the_knees_point(tmp_path):
    either = load_robot(_go1_variant(tmp_path, _no_home))
    assert either.spec.knee_sign == (-1, -1, -1, -1)  # a tie: the tutorial's bend
    forward = {"RR": {"knee": "forward"}, "RL": {"knee": "forward"}}
    x_stance = load_robot(_go1_variant(tmp_path, _no_home, legs_extra=forward))
    assert x_stance.spec.knee_sign == (-1, -1, 1, 1)
    knees = np.asarray(x_stance.spec.nominal_joint_angles)[2::3]
    assert np.all(knees[:2] < 0) and np.all(knees[2:] > 0)
    with pytest.raises(RobotSpecError, match=r"legs\.RR\.knee: the nominal stance bends RR's "
                                             "knee the other way"):
        load_robot(_go1_variant(tmp_path, lambda mj: None, legs_extra=forward))


def _sites_only(path: Path, tmp_path: Path, sites: dict) -> Path:
    spec = yaml.safe_load(path.read_text())
    spec["mjcf"] = str((path.parent / spec["mjcf"]).resolve())
    for leg, site in sites.items():
        spec["legs"][leg].pop("foot_geom", None)
        spec["legs"][leg].pop("foot_body", None)
        spec["legs"][leg]["foot_site"] = site
    out = tmp_path / "sites.yaml"
    out.write_text(yaml.safe_dump(spec))
    return out


def test_feet_named_by_sites_alone(tmp_path):
    go1_spec = HERE.parent / "quad_jax" / "robot" / "models" / "go1.yaml"
    robot = load_robot(_sites_only(go1_spec, tmp_path, {l: f"{l}_foot_site" for l in LEG_NAMES}))
    reference = load_robot("go1")
    assert robot.foot_geom_ids == reference.foot_geom_ids
    assert robot.spec.foot_sites == tuple(f"{l}_foot_site" for l in LEG_NAMES)
    with pytest.raises(RobotSpecError, match=r"legs\.FR\.foot_site: site 'imu' is on body "
                                             "'trunk', which holds no colliding sphere"):
        load_robot(_sites_only(go1_spec, tmp_path, {**{l: f"{l}_foot_site" for l in LEG_NAMES},
                                                    "FR": "imu"}))


@pytest.mark.skipif(not (MENAGERIE / "barkour_vb_scene.xml").is_file(),
                    reason="Menagerie fixtures absent")
def test_barkour_vb_with_foot_sites_loads_stands_and_simulates(tmp_path):
    from quad_jax.sim.native import native_rollout
    from quad_jax.sim.rollout import SimConfig, Simulator

    sites = {"FR": "foot_front_right", "FL": "foot_front_left", "RR": "foot_hind_right",
             "RL": "foot_hind_left"}
    robot = load_robot(_sites_only(MENAGERIE / "specs" / "barkour_vb.yaml", tmp_path, sites))
    assert robot.spec.foot_sites == tuple(sites.values()) and robot.fk_error < 1e-5
    assert stand_test(robot)["problem"] is None
    sim = Simulator(robot, SimConfig(duration=0.5))
    log, metrics = native_rollout(sim, sim.default_gait(step_time=0.4, step_length=0.1))
    assert np.all(np.isfinite(log.qpos)) and not metrics["fell"]


def test_the_knee_direction_variants_bend_as_named(tmp_path, load_experiment):
    module = load_experiment("knee_directions")
    signs = {"><": (-1, -1, 1, 1), "<<": (-1, -1, -1, -1), ">>": (1, 1, 1, 1),
             "<>": (1, 1, -1, -1)}
    for knees, expected in signs.items():
        robot = load_robot(module.write_variant(knees, tmp_path))
        assert robot.spec.knee_sign == expected, knees
        assert robot.spec.l1 == pytest.approx((0.18, 0.18, 0.225, 0.225))
