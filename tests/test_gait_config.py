"""Tests of quad_jax.gait.config: YAML gait files, validation errors, round trips."""

from __future__ import annotations

import re
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from quad_jax.gait import config as C
from quad_jax.gait import planner as P
from quad_jax.gait.config import ConfigError

REPO = Path(__file__).resolve().parents[1]
TUTORIAL_CONFIG = REPO / "configs" / "gait_config.yaml"

VALID = """\
leg:
  l1: 0.25
  l2: 0.25
gait:
  step_time: 1.0
  step_length: 0.06
  step_height: 0.05
  z_base: 0.45
  phase_offset: [0.0, 0.5, 0.5, 0.0]
"""


def _write(tmp_path: Path, text: str, name: str = "gait.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _edit(**gait) -> str:
    """The valid file with some gait keys replaced (value given as YAML text)."""
    lines = VALID.splitlines()
    for key, value in gait.items():
        lines = [ln for ln in lines if not ln.strip().startswith(f"{key}:")]
        lines.append(f"  {key}: {value}")
    return "\n".join(lines) + "\n"


def _assert_error(path: Path, *fragments: str) -> str:
    with pytest.raises(ConfigError, match=re.escape(str(path))) as info:
        C.load_gait_file(path)
    msg = str(info.value)
    for fragment in fragments:
        assert re.search(fragment, msg), f"{fragment!r} not in:\n{msg}"
    return msg


def _assert_params_equal(a: P.GaitParams, b: P.GaitParams, atol=0.0):
    for field, x, y in zip(P.GaitParams._fields, a, b):
        assert np.shape(x) == np.shape(y), field
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), atol=atol, err_msg=field)


# ----------------------------------------------------------------------------
# Loading and round trips
# ----------------------------------------------------------------------------


def test_tutorial_config_loads_and_matches_planner_defaults():
    cfg = C.load_gait_file(TUTORIAL_CONFIG)
    assert (cfg.leg.l1, cfg.leg.l2) == (0.25, 0.25)
    assert cfg.gait.phase_offset == [0.0, 0.5, 0.5, 0.0]
    assert cfg.gait.swing == "sine"
    _assert_params_equal(C.gait_params(cfg.gait), P.TrotGaitPlanner().params)
    assert C.leg_geometry(cfg.leg) == P.LegGeometry()


def test_empty_file_gives_defaults(tmp_path):
    cfg = C.load_gait_file(_write(tmp_path, ""))
    _assert_params_equal(C.gait_params(cfg.gait), P.TrotGaitPlanner().params)


def test_integer_values_accepted(tmp_path):
    cfg = C.load_gait_file(_write(tmp_path, _edit(step_time="1", phase_offset="[0, 0.5, 0.5, 0]")))
    assert cfg.gait.step_time == 1.0


def test_named_gait_supplies_offsets_and_duty(tmp_path):
    text = "gait:\n  name: walk\n  z_base: 0.4\n"
    params = C.gait_params(C.load_gait_file(_write(tmp_path, text)).gait)
    np.testing.assert_allclose(params.offsets, P.GaitParams.from_gait("walk").offsets)
    assert float(params.duty) == 0.75
    # Explicit values win over the named gait.
    text = "gait:\n  name: walk\n  duty: 0.8\n  phase_offset: [0.0, 0.1, 0.2, 0.3]\n"
    params = C.gait_params(C.load_gait_file(_write(tmp_path, text)).gait)
    assert float(params.duty) == pytest.approx(0.8)
    np.testing.assert_allclose(params.offsets, [0.0, 0.1, 0.2, 0.3], atol=1e-7)


def test_write_then_load_round_trip_bezier(tmp_path):
    rng = np.random.default_rng(7)
    controls = np.asarray(P.GaitParams.create().swing_controls) + rng.normal(0, 0.05, (8, 2))
    params = P.GaitParams.create(step_time=0.55, step_length=0.09, step_height=0.07,
                                 z_base=0.41, duty=0.62, offsets=(0.0, 0.5, 0.25, 0.75),
                                 swing_controls=controls, penetration=-0.004, axial_support=0.7,
                                 stance_stiffness=0.8, stance_damping=1.4)
    leg = C.LegConfig(l1=0.26, l2=0.24)
    path = C.write_gait_file(tmp_path / "sub" / "opt.yaml", params, swing="bezier", leg=leg)
    assert path.is_file()
    cfg = C.load_gait_file(path)
    assert cfg.gait.swing == "bezier"
    assert cfg.leg == leg
    _assert_params_equal(C.gait_params(cfg.gait), params, atol=1e-7)


def test_write_then_load_round_trip_per_leg_swing(tmp_path):
    rng = np.random.default_rng(11)
    shared = np.asarray(P.GaitParams.create().swing_controls)
    controls = shared[None] + rng.normal(0, 0.05, (4,) + shared.shape)
    params = P.GaitParams.create(step_time=0.45, step_length=0.12, step_height=0.06,
                                 z_base=0.42, duty=0.55, swing_controls=controls)
    path = C.write_gait_file(tmp_path / "per_leg.yaml", params, swing="bezier")
    assert "four lists (legs FR, FL, RR, RL)" in path.read_text()
    cfg = C.load_gait_file(path)
    assert np.asarray(cfg.gait.swing_controls).shape == (4,) + shared.shape
    back = C.gait_params(cfg.gait)
    _assert_params_equal(back, params, atol=1e-7)
    # float32 parameters reload bit for bit
    p32 = jax.tree.map(lambda x: jnp.asarray(x, jnp.float32), params)
    again = C.load_gait_file(C.write_gait_file(tmp_path / "f32.yaml", p32, swing="bezier"))
    np.testing.assert_array_equal(C.gait_params(again.gait, jnp.float32).swing_controls,
                                  p32.swing_controls)


@pytest.mark.parametrize("controls,shape", [
    ("[[[0.1, 0.5]], [[0.1, 0.5]], [[0.1, 0.5]]]", r"\(3, 1, 2\)"),
    ("[[[0.1, 0.5, 0.2]], [[0.1, 0.5, 0.2]], [[0.1, 0.5, 0.2]], [[0.1, 0.5, 0.2]]]",
     r"\(4, 1, 3\)"),
    ("[[0.1, 0.5, 0.2]]", r"\(1, 3\)"),
])
def test_swing_controls_of_a_wrong_shape(tmp_path, controls, shape):
    path = _write(tmp_path, _edit(swing="bezier", swing_controls=controls))
    msg = _assert_error(path, r"gait\.swing_controls", f"has shape {shape}",
                        r"allowed: .*shared by the legs, or 4 such lists \(legs FR, FL, RR, RL\)",
                        r"\(got \[\[")
    assert "\n" not in msg


def test_swing_controls_of_unequal_legs(tmp_path):
    ragged = "[[[0.1, 0.5]], [[0.1, 0.5]], [[0.1, 0.5]], [[0.1, 0.5], [0.2, 0.6]]]"
    path = _write(tmp_path, _edit(swing="bezier", swing_controls=ragged))
    _assert_error(path, r"gait\.swing_controls", "numbers of one array shape", "allowed: ")


def test_penetration_and_axial_support_are_checked(tmp_path):
    path = _write(tmp_path, _edit(penetration="0.2"))
    _assert_error(path, r"gait\.penetration = 0\.2 m", r"z_base \+ penetration in")
    path = _write(tmp_path, _edit(axial_support="3.0"))
    _assert_error(path, r"gait\.axial_support", r"less than or equal to 2", r"3\.0")
    path = _write(tmp_path, _edit(stance_stiffness="-0.5"))
    _assert_error(path, r"gait\.stance_stiffness", r"greater than 0", r"-0\.5")


def test_round_trip_wraps_negative_offsets(tmp_path):
    params = P.GaitParams.create(offsets=(0.0, -0.5, 0.5, 0.0))
    cfg = C.load_gait_file(C.write_gait_file(tmp_path / "o.yaml", params, swing="sine"))
    np.testing.assert_allclose(C.gait_params(cfg.gait).offsets, [0.0, 0.5, 0.5, 0.0])


# ----------------------------------------------------------------------------
# Errors name the file, the field and the value
# ----------------------------------------------------------------------------


def test_unknown_key(tmp_path):
    path = _write(tmp_path, _edit(stepp_time="1.0"))
    _assert_error(path, r"gait\.stepp_time", "unknown key", r"1\.0")
    path = _write(tmp_path, VALID + "body:\n  mass: 12\n", "top.yaml")
    _assert_error(path, "body", "unknown key")


def test_wrong_type(tmp_path):
    path = _write(tmp_path, _edit(step_length="fast"))
    _assert_error(path, r"gait\.step_length", "valid number", "'fast'")
    path = _write(tmp_path, _edit(step_time='"1.0"'), "quoted.yaml")  # a string, not a float
    _assert_error(path, r"gait\.step_time", r"'1\.0'")


def test_negative_leg_length(tmp_path):
    path = _write(tmp_path, VALID.replace("l1: 0.25", "l1: -0.25"))
    _assert_error(path, r"leg\.l1", "greater than 0", r"-0\.25")


@pytest.mark.parametrize("duty,rule", [("0", "greater than or equal to 0.05"),
                                       ("1.5", "less than or equal to 0.95"),
                                       ("1.0", "less than or equal to 0.95"),
                                       ("0.01", "greater than or equal to 0.05")])
def test_duty_outside_unit_interval(tmp_path, duty, rule):
    path = _write(tmp_path, _edit(duty=duty))
    _assert_error(path, r"gait\.duty", rule, re.escape(duty))


def test_phase_offset_wrong_length(tmp_path):
    path = _write(tmp_path, _edit(phase_offset="[0.0, 0.5, 0.5]"))
    _assert_error(path, r"gait\.phase_offset", r"4 items", r"\[0\.0, 0\.5, 0\.5\]")


def test_phase_offset_out_of_range(tmp_path):
    path = _write(tmp_path, _edit(phase_offset="[0.0, 0.5, 1.5, 0.0]"))
    _assert_error(path, r"gait\.phase_offset", r"\[0, 1\)", r"1\.5")


def test_z_base_unreachable(tmp_path):
    path = _write(tmp_path, _edit(z_base="0.6"))
    _assert_error(path, r"z_base", r"0\.6", r"l1=0\.25", r"0\.5")


def test_step_length_too_long(tmp_path):
    path = _write(tmp_path, _edit(step_length="0.5"))
    _assert_error(path, r"step_length", r"0\.5", "too long")


def test_step_height_into_inner_radius(tmp_path):
    text = VALID.replace("l2: 0.25", "l2: 0.15")  # inner radius 0.1, outer 0.4
    text = text.replace("z_base: 0.45", "z_base: 0.3").replace("step_height: 0.05",
                                                                 "step_height: 0.25")
    _assert_error(_write(tmp_path, text), r"step_height", r"0\.25", "inner")


def test_unknown_gait_name(tmp_path):
    path = _write(tmp_path, _edit(name="canter"))
    msg = _assert_error(path, r"gait\.name", "'canter'")
    for name in ("trot", "walk", "gallop"):
        assert name in msg


def test_unknown_swing_type(tmp_path):
    _assert_error(_write(tmp_path, _edit(swing="cubic")), r"gait\.swing", "'cubic'")


def test_not_yaml(tmp_path):
    path = _write(tmp_path, "gait: [1, 2\n  step_time: :\n")
    _assert_error(path, "not valid YAML")
    path = _write(tmp_path, "- 1\n- 2\n", "list.yaml")
    _assert_error(path, "mapping", "list")


def test_missing_file(tmp_path):
    path = tmp_path / "nope.yaml"
    _assert_error(path, "does not exist")


def test_validate_dict_source_name():
    with pytest.raises(ConfigError, match=r"^invalid config <dict>: field 'gait\.duty'[^\n]*$"):
        C.validate(C.GaitFile, {"gait": {"duty": 2.0}})
