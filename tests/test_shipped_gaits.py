"""The built-in robots' shipped gaits (quad_jax.robot.shipped_gaits) and their use by simulate/replay."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from quad_jax import cli
from quad_jax.gait import config as gait_config
from quad_jax.robot import shipped_gaits
from quad_jax.jobs import simulate
from quad_jax.robot.loader import BUILTIN_ROBOTS, builtin_spec_path, load_robot

COMMANDED = {"planar": 1.0, "go1": 0.8}  # m/s, docs/results.md "Shipped gaits"
ROBOTS_DIR = Path(__file__).resolve().parents[1] / "quad_jax" / "robot" / "models"


def test_every_builtin_robot_ships_a_gait():
    assert set(COMMANDED) == set(BUILTIN_ROBOTS)
    for name in BUILTIN_ROBOTS:
        path = shipped_gaits.shipped_gait_path(name)
        assert path == builtin_spec_path(name).with_name(f"{name}_gait.yaml"), name
        assert path.is_file()
        assert shipped_gaits.display_path(path) == f"quad_jax/robot/models/{name}_gait.yaml"
    assert shipped_gaits.shipped_gait_path("no_such_robot") is None
    assert shipped_gaits.shipped_gait_path("go1.yaml") is None


@pytest.mark.parametrize("name", sorted(COMMANDED))
def test_shipped_gait_loads_and_is_reachable(name):
    path = shipped_gaits.shipped_gait_path(name)
    text = path.read_text()
    # the header says which command produced it
    assert text.startswith("#") and "quad-jax optimize" in text.split("\nrobot:")[0]
    gait_file = gait_config.load_gait_file(path)
    spec = load_robot(name).spec
    assert gait_file.robot == name and gait_file.commanded_speed == COMMANDED[name]
    assert (gait_file.leg.l1, gait_file.leg.l2) == pytest.approx((spec.l1[0], spec.l2[0]))
    assert len(set(spec.l1 + spec.l2)) == 1  # one leg geometry: the file states it once
    gait_config.check_legs_reachable(gait_file.gait, list(zip(spec.l1, spec.l2)))
    assert gait_file.gait.swing == "bezier" and gait_file.gait.swing_controls is not None


def test_pyproject_ships_the_gaits_as_package_data():
    tomllib = pytest.importorskip("tomllib")  # Python 3.11+

    pyproject = tomllib.loads((ROBOTS_DIR.parents[2] / "pyproject.toml").read_text())
    patterns = pyproject["tool"]["setuptools"]["package-data"]["quad_jax.robot.models"]
    for name in BUILTIN_ROBOTS:
        assert any(Path(f"{name}_gait.yaml").match(p) for p in patterns), name


@pytest.mark.parametrize("name", sorted(COMMANDED))
def test_prepare_without_gait_uses_the_shipped_gait(name):
    setup = simulate.prepare(name, None, seconds=0.2)
    path = shipped_gaits.shipped_gait_path(name)
    assert setup.gait_source == f"shipped gait of {name} (quad_jax/robot/models/{name}_gait.yaml)"
    assert setup.commanded_speed == COMMANDED[name]
    assert setup.swing_type == "bezier"
    expected = gait_config.gait_params(gait_config.load_gait_file(path).gait)
    for key in ("step_time", "step_length", "step_height", "z_base", "duty"):
        assert float(getattr(setup.params, key)) == float(getattr(expected, key)), key
    # a loaded built-in Robot is recognised as well, and --gait still wins
    assert simulate.prepare(setup.robot, None, 0.2).gait_source == setup.gait_source
    explicit = simulate.prepare(name, str(path), 0.2)
    assert explicit.gait_source == str(path) and explicit.commanded_speed == COMMANDED[name]


def _user_planar(tmp_path, name):
    spec = yaml.safe_load((ROBOTS_DIR / "planar.yaml").read_text())
    spec["mjcf"] = str(ROBOTS_DIR / "planar.xml")
    spec["name"] = name
    path = tmp_path / f"{name}_user.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


@pytest.mark.parametrize("name", ["my_planar", "planar"])
def test_user_spec_keeps_the_default_trot(tmp_path, name):
    # a user spec has no shipped gait, even when it is named like a built-in
    path = _user_planar(tmp_path, name)
    robot = load_robot(str(path))
    assert shipped_gaits.shipped_gait_of(robot) is None
    setup = simulate.prepare(str(path), None, seconds=0.2)
    assert setup.gait_source.startswith(f"default trot of {name} (the tutorial's 0.12 m/s")
    assert "quad-jax optimize --robot" in setup.gait_source
    assert setup.commanded_speed is None
    default = setup.sim.default_gait()
    assert float(setup.params.step_time) == float(default.step_time)
    assert float(setup.params.z_base) == float(default.z_base)


def test_cli_gait_help_names_the_shipped_gait(capsys):
    for command in ("simulate", "replay"):
        assert cli.main([command, "--help"]) == 0
        text = " ".join(capsys.readouterr().out.split())
        assert "shipped" in text and "<robot>_gait.yaml" in text, command


# |v - commanded| / commanded allowed on the nominal model without a push. The gaits were
# optimised (and verified within 5 %) on randomised, pushed models carrying a payload;
# go1's runs faster on the bare nominal model (docs/results.md "Shipped gaits").
NOMINAL_TOLERANCE = {"planar": 0.02, "go1": 0.08}


@pytest.mark.parametrize("name", sorted(COMMANDED))
def test_shipped_gait_walks_at_its_commanded_speed_natively(name, monkeypatch):
    # replay without --gait (native MuJoCo, seconds, no compile; MJX agrees within 1 %,
    # summary.json mjx_vs_native of the producing runs): 1 s start-up + 2 s measured.
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    metrics = simulate.replay(name, None, seconds=3.0, realtime=False, progress=False)
    assert metrics["fell"] == 0.0 and metrics["warmup"] == 1.0
    assert metrics["commanded_speed"] == COMMANDED[name]
    v, commanded = metrics["mean_forward_velocity"], COMMANDED[name]
    assert np.isfinite(v) and abs(v - commanded) <= NOMINAL_TOLERANCE[name] * commanded, v


@pytest.mark.slow
def test_shipped_gaits_experiment_short(tmp_path, load_experiment):
    import json

    module = load_experiment("shipped_gaits")
    assert module.main(["--out", str(tmp_path), "--robots", "planar", "--seeds", "2",
                        "--seconds", "1"]) == 0
    record = json.loads((tmp_path / "shipped_gaits.json").read_text())
    (r,) = record["robots"]
    assert r["robot"] == "planar" and r["commanded_speed"] == 1.0 and r["num_rollouts"] == 2
    assert r["gait_file"] == "quad_jax/robot/models/planar_gait.yaml" and r["warmup"] == 0.0
    assert len(r["speeds"]) == len(r["fell"]) == len(r["pushes"]["force"]) == 2
    assert r["speed_median"] == pytest.approx(float(np.median(r["speeds"])))
    assert r["falls"] == sum(r["fell"]) == r["verification"]["falls"]
    assert 0.5 < r["speed_median"] < 1.5  # the shipped gait walks over the short rollouts
    assert module.main(["--out", str(tmp_path), "--robots", "go2"]) == 2
