"""Leg models derived from the MJCF (quad_jax.robot.leg_mapping), MJX preparation and PD gains.

Variants of the built-in go1 (knee hinged about the opposite axis, thighs tilted in the
zero pose, a pitch joint off the abduction axis, full collisions and native solver
settings) are written with MuJoCo's MjSpec into tmp_path.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
import yaml

from quad_jax.robot import leg_mapping
from quad_jax.sim import native
from quad_jax.robot.loader import LEG_NAMES, RobotSpecError, load_robot
from quad_jax.sim.rollout import SimConfig, Simulator

ROBOTS_DIR = Path(__file__).resolve().parents[1] / "quad_jax" / "robot" / "models"
TILT = 0.3  # rad: thighs of the tilted variant, rotated about +y in the zero pose


def _variant(tmp_path: Path, edit=None, spec_extra: dict | None = None, name="variant"):
    """A go1 copy edited by ``edit(MjSpec)``, and a minimal spec naming only legs and feet."""
    mj = mujoco.MjSpec.from_file(str(ROBOTS_DIR / "go1.xml"))
    if edit is not None:
        edit(mj)
    xml = tmp_path / f"{name}.xml"
    xml.write_text(mj.to_xml())
    legs = {leg: {"joints": [f"{leg}_hip_joint", f"{leg}_thigh_joint", f"{leg}_calf_joint"],
                  "foot_geom": f"{leg}_foot"} for leg in LEG_NAMES}
    spec = {"mjcf": xml.name, "legs": legs, **(spec_extra or {})}
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


def _flip_knees(mj):
    key = mj.key("home")
    qpos = list(key.qpos)
    for i, leg in enumerate(LEG_NAMES):
        knee = mj.joint(f"{leg}_calf_joint")
        knee.axis = [0, -1, 0]
        lo, hi = knee.range
        knee.range = [-hi, -lo]
        qpos[7 + 3 * i + 2] *= -1
    key.qpos = qpos


def _flip_abduction(mj):
    key = mj.key("home")
    qpos = list(key.qpos)
    for i, leg in enumerate(LEG_NAMES):
        hip = mj.joint(f"{leg}_hip_joint")
        hip.axis = [-1, 0, 0]
        lo, hi = hip.range
        hip.range = [-hi, -lo]
        qpos[7 + 3 * i] *= -1
    key.qpos = qpos


def _tilt_thighs(mj):
    key = mj.key("home")
    qpos = list(key.qpos)
    for i, leg in enumerate(LEG_NAMES):
        mj.body(f"{leg}_thigh").quat = [math.cos(TILT / 2), 0, math.sin(TILT / 2), 0]
        joint = mj.joint(f"{leg}_thigh_joint")
        lo, hi = joint.range
        joint.range = [lo - TILT, hi - TILT]
        qpos[7 + 3 * i + 1] -= TILT
    key.qpos = qpos


GO1_GAINS = {"pd_gains": {"kp": 80.0, "kd": 2.0}}


@pytest.fixture(scope="module")
def go1():
    return load_robot("go1")


@pytest.fixture(scope="module")
def mapped_go1(tmp_path_factory):
    """go1 with flipped knee and abduction axes and tilted thighs, its gains as go1's:
    the same robot."""
    tmp = tmp_path_factory.mktemp("mapped")
    return load_robot(_variant(
        tmp, lambda mj: (_flip_knees(mj), _flip_abduction(mj), _tilt_thighs(mj)), GO1_GAINS))


def test_derived_geometry_equals_the_builtin_specs():
    planar, go1 = load_robot("planar"), load_robot("go1")
    assert (planar.spec.l1, planar.spec.l2, planar.spec.abduction_offset) == (
        (0.25,) * 4, (0.25,) * 4, None)
    for values, expected in zip((go1.spec.l1, go1.spec.l2, go1.spec.abduction_offset),
                                (0.213, 0.213, 0.08)):
        assert len(set(values)) == 1 and values[0] == pytest.approx(expected)  # one geometry
    assert go1.spec.hip_positions[0] == pytest.approx((0.1881, -0.04675, 0.0))
    assert planar.spec.hip_positions[1] == pytest.approx((0.3, 0.15, 0.0))
    for robot in (planar, go1):
        assert set(robot.spec.joint_sign) == {1} and set(robot.spec.joint_offset) == {0.0}
        assert robot.fk_error < 1e-6


def test_a_spec_of_legs_and_feet_only_loads_like_the_full_spec(tmp_path, go1):
    robot = load_robot(_variant(tmp_path))
    s, ref = robot.spec, go1.spec
    assert (s.l1, s.l2, s.abduction_offset) == (ref.l1, ref.l2, ref.abduction_offset)
    np.testing.assert_allclose(s.hip_positions, ref.hip_positions, atol=1e-9)
    assert s.nominal_joint_angles == pytest.approx(ref.nominal_joint_angles)  # key 'home'
    assert s.base_body == "trunk" and s.base_joints == "free" and s.name == "variant"
    assert robot.prepared == ()  # go1 is already prepared for MJX
    assert s.kp == robot.suggested_kp and s.kd == robot.suggested_kd
    assert 50 <= s.kp[0] <= 200 and all(0 < v < 10 for v in s.kd)


def test_opposite_knee_axes_and_tilted_zero_poses_are_mapped(mapped_go1, go1):
    s = mapped_go1.spec
    assert s.joint_sign[:3] == (-1, 1, -1)
    assert s.joint_offset[:3] == pytest.approx((0.0, -TILT, 0.0), abs=1e-6)  # XML digits
    assert s.l1 + s.l2 + s.abduction_offset == pytest.approx((0.213,) * 8 + (0.08,) * 4)
    assert s.knee_sign == go1.spec.knee_sign
    assert s.nominal_z_base == pytest.approx(go1.spec.nominal_z_base, abs=1e-4)  # go1: 5 digits
    assert mapped_go1.fk_error < 1e-6


def test_a_mapped_robot_walks_exactly_like_the_original(mapped_go1, go1):
    config = SimConfig(duration=0.4, warmup=0.1)
    runs = []
    for robot in (go1, mapped_go1):
        sim = Simulator(robot, config)
        log, metrics = native.native_rollout(sim, sim.default_gait())
        runs.append(log.qpos[:, :7])
    # Flipped axes map exactly; the MJCF that MjSpec writes keeps the tilt's quaternion
    # to about 2e-7 rad, which the contacts grow to under 1e-4 m over the rollout.
    np.testing.assert_allclose(runs[1], runs[0], atol=2e-4)
    assert np.ptp(runs[0][:, 0]) > 0.01  # the base moved


def test_a_wrong_link_length_is_an_error(tmp_path):
    path = _variant(tmp_path, spec_extra={"leg_geometry": {"l2": 0.25}})
    with pytest.raises(RobotSpecError, match=r"leg_geometry\.l2: value 0\.25 for FR but the "
                                             r"MJCF gives 0\.2130 m"):
        load_robot(path)


def test_a_knee_axis_not_parallel_to_the_pitch_axis_is_an_error(tmp_path):
    def edit(mj):
        mj.joint("RL_calf_joint").axis = [1, 0, 0]
    with pytest.raises(RobotSpecError, match=r"legs\.RL\.joints: knee joint 'RL_calf_joint' .*"
                                             r"must hinge parallel"):
        load_robot(_variant(tmp_path, edit))


def test_a_pitch_joint_below_the_abduction_axis_is_an_error(tmp_path):
    def edit(mj):
        mj.body("FL_thigh").pos = [0, 0.08, -0.03]
    with pytest.raises(RobotSpecError, match=r"legs\.FL\.joints: pitch joint .* lies \+0\.0300 m "
                                             r"below the abduction axis"):
        load_robot(_variant(tmp_path, edit))


def test_a_hidden_link_offset_fails_the_kinematic_check(tmp_path):
    """Calves rolled outwards by 0.3 rad: their knee axes stay within the axis tolerance
    of the pitch axes, but the leg model cannot describe the tilted chain."""
    def edit(mj):
        for leg in LEG_NAMES:
            side = 1 if leg.endswith("L") else -1
            mj.body(f"{leg}_calf").quat = [math.cos(0.15), side * math.sin(0.15), 0, 0]
    with pytest.raises(RobotSpecError, match=r"legs\.FR: the leg model .* disagrees with MuJoCo's forward "
                                             r"kinematics by \d\.\d+ m \(tolerance 0\.002 m\)"):
        load_robot(_variant(tmp_path, edit))


def test_fk_check_poses_cover_the_ranges():
    poses = leg_mapping.check_poses(np.array([0.0, 0.9, -1.8]),
                                    [(-0.8, 0.8), (-math.inf, math.inf), (-2.8, -0.9)])
    assert poses.shape == (2 + leg_mapping.NUM_CHECK_POSES, 3)
    assert np.all(poses[:, 2] <= -0.9) and np.all(poses[:, 2] >= -2.8)
    assert np.ptp(poses[:, 1]) > 1.0


# -------------------------------------------------------------------- MJX preparation


def _native_model(mj):
    """What a model written for native MuJoCo looks like: every geom colliding, elliptic
    cones, many solver iterations, a 2 ms timestep, feet with rolling friction."""
    mj.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    mj.option.iterations, mj.option.ls_iterations, mj.option.timestep = 100, 50, 0.002
    for geom in mj.geoms:
        geom.contype, geom.conaffinity = 1, 1
        if geom.name.endswith("_foot"):
            geom.condim = 6


def test_a_native_model_is_prepared_for_mjx(tmp_path):
    robot = load_robot(_variant(tmp_path, _native_model, GO1_GAINS))
    m = robot.mj_model
    text = "; ".join(robot.prepared)
    for part in ("geoms no longer collide", "elliptic -> pyramidal", "iterations 100 -> 1",
                 "ls_iterations 50 -> 5", "contact dimension 6 -> 3", "timestep 0.002 -> 0.004"):
        assert part in text, text
    colliding = {g for g in range(m.ngeom) if m.geom_contype[g] or m.geom_conaffinity[g]}
    assert colliding == set(robot.foot_geom_ids) | {robot.floor_geom_id}
    assert (m.opt.iterations, m.opt.cone, m.opt.timestep) == (1, mujoco.mjtCone.mjCONE_PYRAMIDAL,
                                                              0.004)


def test_prepare_for_mjx_false_keeps_the_model(tmp_path):
    robot = load_robot(_variant(tmp_path, _native_model,
                                {**GO1_GAINS, "prepare_for_mjx": False, "timestep": 0.002}))
    m = robot.mj_model
    assert robot.prepared == ()
    assert (m.opt.iterations, m.opt.cone) == (100, mujoco.mjtCone.mjCONE_ELLIPTIC)
    warning = next(n for n in robot.notes if n.startswith("prepare_for_mjx is false"))
    for part in ("colliding geoms besides the feet", "elliptic", "100 solver iterations",
                 "timestep 0.002 s (2.0x"):
        assert part in warning, warning
    assert sum(bool(m.geom_contype[g]) for g in range(m.ngeom)) == m.ngeom


def test_keep_collisions_names_geoms(tmp_path):
    def edit(mj):
        _native_model(mj)
        mj.geoms[1].name = "trunk_box"
    robot = load_robot(_variant(tmp_path, edit, {**GO1_GAINS, "keep_collisions": ["trunk_box"]}))
    g = mujoco.mj_name2id(robot.mj_model, mujoco.mjtObj.mjOBJ_GEOM, "trunk_box")
    assert robot.mj_model.geom_conaffinity[g] == 1
    with pytest.raises(RobotSpecError, match=r"keep_collisions: geom 'nope' not in"):
        load_robot(_variant(tmp_path, edit, {**GO1_GAINS, "keep_collisions": ["nope"]}))


# ---------------------------------------------------------------------------- gains


def test_unstable_gains_are_a_warning_with_the_suggestion(tmp_path, caplog):
    spec = {"pd_gains": {"kp": 50.0, "kd": 40.0}, "timestep": 0.002}
    with caplog.at_level("WARNING", logger="quad_jax.robot.loader"):
        robot = load_robot(_variant(tmp_path, spec_extra=spec))
    warning = next(n for n in robot.notes if n.startswith("pd_gains.kd"))
    assert "diverges above 2" in warning and "suggested: kp" in warning
    assert "pd_gains.kd" in caplog.text


def test_torque_limits_the_stance_load_uses_up_are_a_warning(tmp_path):
    robot = load_robot(_variant(tmp_path, spec_extra={**GO1_GAINS, "torque_limits": 5.0}))
    assert any(n.startswith("torque_limits: holding 50% of the weight") for n in robot.notes)


def test_suggested_gains_stand_every_robot_without_warnings(go1):
    from quad_jax.robot.standing import stand_test

    planar = load_robot("planar")
    for robot in (planar, go1):
        assert not [n for n in robot.notes if n.startswith("pd_gains")]
        assert robot.suggested_kp[0] == pytest.approx(max(robot.stance_load.torque) / 0.1, rel=0.1)
    result = stand_test(go1, seconds=0.5)
    assert result["finite"] and result["sag_m"] < 0.03 and result["upright"] > 0.99


def _mesh_calves(mj):
    """Calves whose only geom besides the foot is a colliding mesh (an inline box)."""
    mesh = mj.add_mesh()
    mesh.name = "calf_mesh"
    mesh.uservert = [c for x in (-0.01, 0.01) for y in (-0.01, 0.01) for z in (0.0, -0.2)
                     for c in (x, y, z)]
    for leg in LEG_NAMES:
        for geom in mj.body(f"{leg}_calf").geoms:
            if geom.type == mujoco.mjtGeom.mjGEOM_CAPSULE:
                geom.type, geom.meshname = mujoco.mjtGeom.mjGEOM_MESH, "calf_mesh"
                geom.fromto = [math.nan] * 6
                geom.contype = geom.conaffinity = 1


def test_mesh_legs_with_sphere_feet_load_for_mjx(tmp_path):
    from quad_jax.robot.loader import mjx_model

    robot = load_robot(_variant(tmp_path, _mesh_calves))
    m = robot.mj_model
    meshes = [g for g in range(m.ngeom) if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH]
    assert len(meshes) == 4 and not any(m.geom_contype[g] or m.geom_conaffinity[g]
                                        for g in meshes)
    assert "4 geoms no longer collide" in robot.prepared[0]
    model = mjx_model(robot)  # MJX builds no collision data for the non-colliding meshes
    assert model.ngeom == m.ngeom and all(c is None for c in model._impl.mesh_convex)


def test_without_a_stance_the_feet_stand_below_the_hips_within_the_joint_ranges(tmp_path):
    def edit(mj):
        mj.key("home").name = "crouch"  # not a default stance keyframe
        for leg in ("RR", "RL"):  # hind knees that can only bend positive (ANYmal-like)
            mj.joint(f"{leg}_calf_joint").range = [0.888, 2.818]
            mj.joint(f"{leg}_thigh_joint").range = [-4.501, 0.686]
    robot = load_robot(_variant(tmp_path, edit, GO1_GAINS))
    s = robot.spec
    assert s.nominal_z_base == pytest.approx(0.75 * (s.l1[0] + s.l2[0]), abs=1e-6)
    assert s.knee_sign == (-1, -1, 1, 1)
    knees = np.asarray(s.nominal_joint_angles)[2::3]
    assert np.all(knees[:2] < 0) and np.all(knees[2:] > 0)


def test_a_hip_position_slid_along_the_abduction_axis_is_an_error(tmp_path):
    legs_extra = {"legs": {leg: {"joints": [f"{leg}_hip_joint", f"{leg}_thigh_joint",
                                            f"{leg}_calf_joint"], "foot_geom": f"{leg}_foot"}
                           for leg in LEG_NAMES}}
    legs_extra["legs"]["FR"]["hip_position"] = [0.2181, -0.04675, 0.0]  # 3 cm forward
    with pytest.raises(RobotSpecError, match=r"legs\.FR\.hip_position: .* 0\.0300 m along "
                                             r"the abduction axis"):
        load_robot(_variant(tmp_path, spec_extra=legs_extra))


def test_a_planar_leg_with_a_flipped_knee_is_mapped(tmp_path):
    mj = mujoco.MjSpec.from_file(str(ROBOTS_DIR / "planar.xml"))
    for key in mj.keys:
        key.name = f"unused_{key.name}"  # the default stance, not a keyframe
    for leg in LEG_NAMES:
        knee = mj.joint(f"{leg}_knee")
        knee.axis = [-v for v in knee.axis]
        lo, hi = knee.range
        knee.range = [-hi, -lo]
    (tmp_path / "p.xml").write_text(mj.to_xml())
    legs = {leg: {"joints": [f"{leg}_hip", f"{leg}_knee"], "foot_geom": f"{leg}_foot"}
            for leg in LEG_NAMES}
    (tmp_path / "p.yaml").write_text(yaml.safe_dump({"mjcf": "p.xml", "legs": legs}))
    robot = load_robot(tmp_path / "p.yaml")
    s = robot.spec
    assert s.joint_sign == (1, -1) * 4 and s.knee_sign == (-1,) * 4
    assert s.abduction_offset is None and robot.fk_error < 1e-6
    assert s.nominal_z_base == pytest.approx(0.75 * 0.5, abs=1e-6)
    knees = np.asarray(s.nominal_joint_angles)[1::2]
    assert np.all(knees > 0)  # the robot's knee angle is the model's, negated
