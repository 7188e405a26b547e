"""Tests for quad_jax.robot.loader: built-in robots, spec validation, fixture models (native MuJoCo)."""

from __future__ import annotations

import logging
from pathlib import Path

import mujoco
import numpy as np
import pytest
import yaml

from quad_jax.robot.loader import LEG_NAMES, Robot, RobotSpecError, load_robot

HERE = Path(__file__).resolve().parent
SPECS = HERE / "fixture_specs"
MENAGERIE = HERE.parents[1] / "shared" / "fixtures" / "menagerie"
ROBOTS_DIR = HERE.parent / "quad_jax" / "robot" / "models"

FIXTURES = {
    "go2": ("go2_scene.xml", "home"),
    "anymal_c": ("anymal_c_scene.xml", "standing"),
    "go1_playground": ("go1_scene.xml", "home"),
}


@pytest.fixture(scope="module")
def planar() -> Robot:
    return load_robot("planar")


@pytest.fixture(scope="module")
def go1() -> Robot:
    return load_robot("go1")


# --------------------------------------------------------------------------------------
# helpers: numpy PD standing check
# --------------------------------------------------------------------------------------


def stand(robot: Robot, seconds: float) -> dict:
    """Hold the nominal joint angles with the spec's PD gains and torque limits."""
    m = robot.mj_model
    d = robot.make_data()
    s = robot.spec
    qa, va, ai = list(robot.qpos_joint_adr), list(robot.qvel_joint_adr), list(robot.actuator_ids)
    kp, kd, lim = np.asarray(s.kp), np.asarray(s.kd), np.asarray(s.torque_limits)
    q0 = np.asarray(s.nominal_joint_angles)
    zs, ups, frac = [], [], []
    for _ in range(int(round(seconds / m.opt.timestep))):
        tau = np.clip(kp * (q0 - d.qpos[qa]) - kd * d.qvel[va], -lim, lim)
        d.ctrl[ai] = tau
        mujoco.mj_step(m, d)
        zs.append(d.xpos[robot.base_body_id][2])
        ups.append(d.xmat[robot.base_body_id].reshape(3, 3)[2, 2])
        frac.append(np.max(np.abs(tau) / lim))
    return {
        "z": np.asarray(zs),
        "up_min": float(np.min(ups)),
        "torque_frac_max": float(np.max(frac)),
        "finite": bool(np.all(np.isfinite(d.qpos))),
        "ncon": int(d.ncon),
    }


def assert_stands(robot: Robot, seconds: float, tol: float = 0.03) -> dict:
    res = stand(robot, seconds)
    h0 = robot.spec.nominal_base_height
    assert res["finite"]
    drift = np.max(np.abs(res["z"] - h0))
    assert drift < tol, f"{robot.name}: base height drifted {drift:.4f} m from {h0:.4f}"
    assert res["up_min"] > 0.99, f"{robot.name}: base tilted (up z {res['up_min']:.4f})"
    assert res["torque_frac_max"] < 0.9
    return res


# --------------------------------------------------------------------------------------
# built-ins
# --------------------------------------------------------------------------------------


def test_builtins_load(planar: Robot, go1: Robot):
    assert planar.spec.joints_per_leg == 2 and planar.n_joints == 8
    assert go1.spec.joints_per_leg == 3 and go1.n_joints == 12
    for r in (planar, go1):
        s = r.spec
        assert s.leg_names == LEG_NAMES
        assert len(s.kp) == len(s.kd) == len(s.torque_limits) == len(s.joint_ranges) == r.n_joints
        assert len(s.nominal_joint_angles) == r.n_joints
        assert s.mjcf_path.is_absolute() and s.mjcf_path.is_file()
        assert s.timestep == pytest.approx(0.004)
        assert r.mj_model.opt.iterations == 1 and r.mj_model.opt.ls_iterations in (4, 5)
        assert r.mj_model.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON
        assert r.mj_model.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
        assert r.mj_model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_EULERDAMP
        # qpos joint order = actuator order = spec order for our own models
        assert list(r.qpos_joint_adr) == sorted(r.qpos_joint_adr)
        assert list(r.actuator_ids) == list(range(r.n_joints))
        assert r.converted_actuators == () and r.notes == ()
        assert r.foot_site_ids is not None and r.imu_site_id is not None
        assert mujoco.mj_name2id(r.mj_model, mujoco.mjtObj.mjOBJ_CAMERA, "track") >= 0
        # plain torque motors
        m = r.mj_model
        assert np.all(m.actuator_biastype == 0) and np.all(m.actuator_gainprm[:, 0] == 1)
        assert np.allclose(m.actuator_ctrlrange[:, 1], s.torque_limits)
        # only the 4 feet collide (plus the floor)
        colliding = {g for g in range(m.ngeom) if m.geom_contype[g] or m.geom_conaffinity[g]}
        assert colliding == set(r.foot_geom_ids) | {r.floor_geom_id}
    assert planar.spec.base_joints == "planar" and planar.base_joint_names == ("rootx", "rootz", "rooty")
    assert go1.spec.base_joints == "free" and go1.base_joint_names == ("root",)
    assert planar.spec.pitch_axis == (-1,) * 4 and go1.spec.pitch_axis == (1,) * 4
    assert planar.spec.nominal_z_base == pytest.approx(0.45)
    assert planar.spec.nominal_base_height == pytest.approx(0.47, abs=1e-6)  # 0.45 + r 0.02
    assert go1.spec.nominal_base_height == pytest.approx(2 * 0.213 * np.cos(0.9) + 0.023, abs=1e-6)
    assert go1.spec.lateral_offsets == (-0.08, 0.08, -0.08, 0.08)
    assert go1.total_mass == pytest.approx(12.72, abs=0.05)


def test_spec_hashable_and_stable(planar: Robot, go1: Robot):
    assert hash(planar.spec) == hash(load_robot("planar").spec)
    assert planar.spec == load_robot("planar").spec
    assert planar == load_robot("planar")  # mj_model excluded from eq/hash
    assert hash(go1) != hash(planar)
    {planar.spec: 1, go1.spec: 2, go1: 3}  # usable as dict keys / static jit args


def test_joint_ranges_are_radians(go1: Robot, planar: Robot):
    lo, hi = go1.spec.joint_ranges[2]  # FR knee
    assert lo == pytest.approx(-2.818) and hi == pytest.approx(-0.888)
    assert go1.spec.joint_ranges[0] == pytest.approx((-0.863, 0.863))
    assert go1.spec.joint_ranges[1] == pytest.approx((-0.686, 4.501))
    assert max(abs(v) for rng in planar.spec.joint_ranges for v in rng) > 1.0


def test_nominal_qpos_feet_touch(planar: Robot, go1: Robot):
    for r in (planar, go1):
        d = r.make_data()
        bottoms = [d.geom_xpos[g][2] - rad for g, rad in zip(r.foot_geom_ids, r.foot_radii)]
        assert np.allclose(bottoms, 0.0, atol=1e-6)
        assert d.xpos[r.base_body_id][2] == pytest.approx(r.spec.nominal_base_height, abs=1e-6)
        assert np.allclose(d.qpos[list(r.qpos_joint_adr)], r.spec.nominal_joint_angles)
        # hip-frame z of each foot (z down) is the nominal z_base
        for i, g in enumerate(r.foot_geom_ids):
            hip_world = d.xpos[r.base_body_id] + np.asarray(r.spec.hip_positions[i])
            assert hip_world[2] - d.geom_xpos[g][2] == pytest.approx(r.spec.nominal_z_base, abs=1e-4)


@pytest.mark.parametrize("name", ["planar", "go1"])
def test_builtin_stands(name: str):
    robot = load_robot(name)
    res = assert_stands(robot, 2.0, tol=0.03)
    assert res["ncon"] == 4


def _fk3(q, l1, l2, d, pitch_axis):
    q0, q1, q2 = q
    s = l1 * np.sin(q1) + l2 * np.sin(q1 + q2)
    xp = s if pitch_axis == -1 else -s
    zp = l1 * np.cos(q1) + l2 * np.cos(q1 + q2)
    return np.array([xp, d * np.cos(q0) + zp * np.sin(q0), zp * np.cos(q0) - d * np.sin(q0)])


def test_go1_fk_matches_mujoco(go1: Robot):
    s = go1.spec
    m = go1.mj_model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    lo = np.array([r[0] for r in s.joint_ranges])
    hi = np.array([r[1] for r in s.joint_ranges])
    try:
        from quad_jax.gait.kinematics import spatial_forward_kinematics
    except Exception:  # module absent or incompatible
        spatial_forward_kinematics = None
    for _ in range(20):
        q = rng.uniform(lo, hi)
        d.qpos[:] = go1.nominal_qpos
        d.qpos[list(go1.base_qpos_adr)] = [0.3, -0.2, 0.5, *(lambda v: v / np.linalg.norm(v))(rng.normal(size=4))]
        d.qpos[list(go1.qpos_joint_adr)] = q
        mujoco.mj_kinematics(m, d)
        R = d.xmat[go1.base_body_id].reshape(3, 3)
        for i in range(4):
            qi = q[3 * i:3 * i + 3]
            p_base = R.T @ (d.site_xpos[go1.foot_site_ids[i]] - d.xpos[go1.base_body_id])
            p_hip = p_base - np.asarray(s.hip_positions[i])
            p_hip[2] = -p_hip[2]  # hip frame: z down
            fk = _fk3(qi, s.l1[i], s.l2[i], s.lateral_offsets[i], s.pitch_axis[i])
            np.testing.assert_allclose(fk, p_hip, atol=1e-6)
            if spatial_forward_kinematics is not None:
                jfk = np.asarray(spatial_forward_kinematics(qi, s.l1[i], s.l2[i], s.lateral_offsets[i], s.pitch_axis[i]))
                np.testing.assert_allclose(jfk, p_hip, atol=2e-5)


def test_planar_fk_matches_mujoco(planar: Robot):
    s = planar.spec
    m, d = planar.mj_model, mujoco.MjData(planar.mj_model)
    rng = np.random.default_rng(1)
    for _ in range(10):
        q = np.array([rng.uniform(*r) for r in s.joint_ranges])
        d.qpos[:] = planar.nominal_qpos
        d.qpos[list(planar.qpos_joint_adr)] = q
        mujoco.mj_kinematics(m, d)
        for i in range(4):
            q1, q2 = q[2 * i:2 * i + 2]
            p = d.site_xpos[planar.foot_site_ids[i]] - d.xpos[planar.base_body_id] - np.asarray(s.hip_positions[i])
            x = s.l1[i] * np.sin(q1) + s.l2[i] * np.sin(q1 + q2)
            z = s.l1[i] * np.cos(q1) + s.l2[i] * np.cos(q1 + q2)
            np.testing.assert_allclose([p[0], p[1], -p[2]], [x, 0.0, z], atol=1e-6)


# --------------------------------------------------------------------------------------
# bad specs
# --------------------------------------------------------------------------------------


def _write_bad(tmp_path: Path, edit) -> Path:
    """Copy the planar spec next to a copy of its MJCF, apply ``edit`` to the dict."""
    spec = yaml.safe_load((ROBOTS_DIR / "planar.yaml").read_text())
    spec["mjcf"] = str(ROBOTS_DIR / "planar.xml")
    edit(spec)
    p = tmp_path / "bad_robot.yaml"
    p.write_text(yaml.dump(spec, Dumper=_NoAliasDumper))  # spec files may not use aliases
    return p


class _NoAliasDumper(yaml.SafeDumper):
    def ignore_aliases(self, data):
        return True


def _expect(tmp_path: Path, edit, *patterns: str) -> str:
    p = _write_bad(tmp_path, edit)
    with pytest.raises(RobotSpecError) as info:
        load_robot(p)
    msg = str(info.value)
    assert "bad_robot.yaml" in msg, msg
    for pat in patterns:
        assert pat in msg, f"{pat!r} not in: {msg}"
    return msg


def test_bad_missing_leg(tmp_path):
    def edit(s):
        del s["legs"]["RL"]
    _expect(tmp_path, edit, "legs.RL", "missing", "FR, FL, RR, RL")


def test_bad_unknown_leg(tmp_path):
    def edit(s):
        s["legs"]["XX"] = s["legs"]["RL"]
    _expect(tmp_path, edit, "legs.XX", "unknown key 'XX'", "FR, FL, RR, RL")


def test_bad_joint_count(tmp_path):
    def edit(s):
        s["legs"]["FL"]["joints"] = ["FL_hip", "FL_knee", "FR_hip"]
    _expect(tmp_path, edit, "legs.FL.joints", "expected 2 joints", "FR_hip")


def test_bad_unknown_joint(tmp_path):
    def edit(s):
        s["legs"]["FR"]["joints"] = ["FR_hipp", "FR_knee"]
    msg = _expect(tmp_path, edit, "legs.FR.joints", "'FR_hipp'", "available joints")
    assert "FR_hip'" in msg and "RL_knee" in msg  # lists what exists


def test_bad_unknown_foot_geom(tmp_path):
    def edit(s):
        s["legs"]["RR"]["foot_geom"] = "RR_toe"
    _expect(tmp_path, edit, "legs.RR.foot_geom", "'RR_toe'", "RR_foot")


def test_bad_unknown_key(tmp_path):
    def edit(s):
        s["leg_geometry"]["l3"] = 0.1
    _expect(tmp_path, edit, "leg_geometry.l3", "unknown key 'l3'", "l1, l2, abduction_offset")


def test_bad_negative_length(tmp_path):
    def edit(s):
        s["leg_geometry"]["l1"] = -0.25
    _expect(tmp_path, edit, "leg_geometry.l1", "-0.25", "> 0")


def test_bad_types_and_values(tmp_path):
    def wrong_type(s):
        s["pd_gains"]["kp"] = "stiff"
    _expect(tmp_path, wrong_type, "pd_gains.kp", "'stiff'")

    def wrong_len(s):
        s["pd_gains"]["kd"] = [1.0, 2.0, 3.0]
    _expect(tmp_path, wrong_len, "pd_gains.kd", "list of 3")

    def wrong_axis(s):
        s["legs"]["FR"]["pitch_axis"] = 1
    _expect(tmp_path, wrong_axis, "legs.FR.pitch_axis", "contradicts the MJCF", "-1")

    def bad_base(s):
        s["base_joints"] = "floating"
    _expect(tmp_path, bad_base, "base_joints", "'floating'")

    def bad_z(s):
        s["nominal"]["z_base"] = 0.40
    _expect(tmp_path, bad_z, "nominal.z_base", "0.4")

    def bad_hip(s):
        s["legs"]["FL"]["hip_position"] = [0.25, 0.15, 0.0]
    _expect(tmp_path, bad_hip, "legs.FL.hip_position", "[0.25, 0.15, 0.0]")

    def missing_mjcf(s):
        s["mjcf"] = "nope.xml"
    _expect(tmp_path, missing_mjcf, "mjcf", "'nope.xml'")


def test_unknown_builtin():
    with pytest.raises(RobotSpecError, match="planar, go1"):
        load_robot("no_such_robot")


def test_user_spec_relative_mjcf(tmp_path):
    """A user spec whose mjcf path is relative to the YAML loads and broadcasts lists."""
    (tmp_path / "models").mkdir()
    (tmp_path / "models" / "my.xml").write_text((ROBOTS_DIR / "planar.xml").read_text())
    spec = yaml.safe_load((ROBOTS_DIR / "planar.yaml").read_text())
    spec["mjcf"] = "models/my.xml"
    spec["pd_gains"] = {"kp": 100, "kd": [1, 2, 1, 2, 1, 2, 1, 2]}
    spec["torque_limits"] = None  # read from the motors' ctrlrange
    del spec["nominal"]["z_base"]
    p = tmp_path / "my.yaml"
    p.write_text(yaml.safe_dump(spec))
    r = load_robot(p)
    assert r.spec.mjcf_path == (tmp_path / "models" / "my.xml").resolve()
    assert r.spec.kp == (100.0,) * 8 and r.spec.kd == (1.0, 2.0) * 4
    assert r.spec.torque_limits == (60.0,) * 8
    assert r.spec.nominal_z_base == pytest.approx(0.45, abs=1e-6)


# --------------------------------------------------------------------------------------
# third-party fixtures (skip when ../shared is absent)
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(FIXTURES))
def test_fixture_loads_converts_and_stands(name: str, caplog):
    xml, key = FIXTURES[name]
    if not (MENAGERIE / xml).is_file():
        pytest.skip(f"fixture {MENAGERIE / xml} absent")
    with caplog.at_level(logging.WARNING):
        robot = load_robot(SPECS / f"{name}.yaml")
    s, m = robot.spec, robot.mj_model
    assert s.joints_per_leg == 3 and robot.n_joints == 12 and s.base_joints == "free"
    # legs in our order FR, FL, RR, RL (ANYmal: RF, LF, RH, LH)
    prefixes = {"go2": LEG_NAMES, "go1_playground": LEG_NAMES, "anymal_c": ("RF", "LF", "RH", "LH")}[name]
    for i, pre in enumerate(prefixes):
        assert all(j.startswith(pre) for j in s.joint_names[3 * i:3 * i + 3])
    # every controlled actuator is now a torque motor, mapped by its transmission joint
    assert len(robot.converted_actuators) == 12
    for jid, a, lim in zip(robot.joint_ids, robot.actuator_ids, s.torque_limits):
        assert m.actuator_trnid[a, 0] == jid
        assert m.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_NONE
        assert m.actuator_gaintype[a] == mujoco.mjtGain.mjGAIN_FIXED
        assert m.actuator_gainprm[a, 0] == 1.0 and not m.actuator_gainprm[a, 1:].any()
        assert not m.actuator_biasprm[a].any() and m.actuator_ctrllimited[a]
        assert tuple(m.actuator_ctrlrange[a]) == (-lim, lim)
    # nominal joint angles = the fixture's keyframe
    kid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, key)
    np.testing.assert_allclose(s.nominal_joint_angles, m.key_qpos[kid, list(robot.qpos_joint_adr)])
    if name == "anymal_c":
        assert s.foot_geoms == ("RF_SHANK:sphere", "LF_SHANK:sphere", "RH_SHANK:sphere", "LH_SHANK:sphere")
        assert s.knee_sign == (-1, -1, 1, 1)
    # the leg geometry derived from the MJCF, exact against MuJoCo's FK
    geometry = {"go2": (0.213, 0.213, 0.0955), "anymal_c": (0.285, 0.3275, 0.1972),
                "go1_playground": (0.213, 0.213, 0.08)}[name]
    for i in range(4):
        assert (s.l1[i], s.l2[i], s.abduction_offset[i]) == pytest.approx(geometry, abs=1e-4)
    assert robot.fk_error < 1e-5
    assert not [n for n in robot.notes if n.startswith(("pd_gains", "torque_limits"))]
    assert s.timestep == 0.004
    assert_stands(robot, 1.0, tol=0.03)
