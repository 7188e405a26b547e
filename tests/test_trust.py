"""Hostile and careless input: one clear line and exit 2, nothing executed, nothing lost.

Every case runs the real command line in-process and fails before anything
compiles, so the whole file takes seconds.
"""

from __future__ import annotations

import io
import json
import os
import pickle
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quad_jax.core import checkpoint, files, yaml_io
from quad_jax.cli import main
from quad_jax.opt.config import OptimizeConfig, load_optimize_config

ROBOTS = Path(__file__).resolve().parents[1] / "quad_jax" / "robot" / "models"


def run_cli(capsys, *argv) -> tuple[int, str]:
    code = main(list(argv))
    err = capsys.readouterr().err
    return code, err


def assert_clean_error(code: int, err: str, *fragments: str) -> None:
    assert code == 2, err
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert len(lines[0]) < 2100
    for fragment in fragments:
        assert fragment in lines[0], lines[0]


# ------------------------------------------------------------------ config values
BAD_SETS = [
    ("initial_gait.name=moonwalk", "initial_gait.name"),
    ("randomization.friction=[-1.0,0.0]", "randomization.friction"),
    ("randomization.mass_scale=[0.0,0.0]", "randomization.mass_scale"),
    ("randomization.payload=[-1,0]", "randomization.payload"),
    ("seed=" + "1" + "0" * 24, "seed"),
    ("seed=-1", "seed"),
    ("search_space.bounds.step_time=[.nan, 1.0]", "search_space.bounds.step_time"),
    ("search_space.bounds.step_time=[-5, -1]", "search_space.bounds.step_time"),
    ("search_space.bounds.duty=[0.0, 1.0]", "search_space.bounds.duty"),
    ("search_space.bounds.z_base=[0.9, 1.2]", "z_base"),
    ("search_space.optimise=[moonwalk]", "search_space.optimise"),
    ("objective.weights.speed=.inf", "objective.weights.speed"),
    ("objective.target_speed=.nan", "objective.target_speed"),
    ("estimator.sigma=.inf", "estimator.sigma"),
    ("population.spread=.inf", "population.spread"),
    ("population.select_jitter=.inf", "population.select_jitter"),
    ("population.size=100000", "population.size"),
    ("population.islands=3", "population.islands"),
    ("evaluation.num_rollouts=1000000", "evaluation.num_rollouts"),
    ("evaluation.push.start=[10.0, 20.0]", "evaluation.push.start"),
    ("randomization.push.start=[5.0, 6.0]", "randomization.push.start"),
    ("evaluation.push.force=[.nan, 1]", "evaluation.push.force"),
    ("sim.duration=1000000", "sim.duration"),
    ("sim.warmup=5.0", "sim.warmup"),
    ("initial_gait.step_time=0.000000001", "initial_gait.step_time"),
    ("initial_gait.duty=0.000001", "initial_gait.duty"),
    ("optimizer.iterations=1e3", "optimizer.iterations"),
    ("optimizer.name=rmsprop", "optimizer.name"),
    ("devices=0", "devices"),
    ("nosuchkey=1", "nosuchkey"),
    ("optimizer.nosuchkey=1", "optimizer.nosuchkey"),
    ("optimizer=3", "optimizer"),
    ("robot=no_such_robot", "no_such_robot"),
    ("optimizer.learning_rate=[", "--set optimizer.learning_rate"),
    ("noequals", "--set"),
    ("=3", "--set"),
]


@pytest.mark.parametrize("override,fragment", BAD_SETS, ids=[c[0][:40] for c in BAD_SETS])
def test_bad_set_values_are_one_line_exit_2(capsys, tmp_path, override, fragment):
    code, err = run_cli(capsys, "optimize", "--set", override, "--out", str(tmp_path / "run"))
    assert_clean_error(code, err, fragment)
    assert not (tmp_path / "run").exists()  # nothing written


def test_set_accepts_exponent_floats_and_merges_sections():
    cfg = load_optimize_config(None, ["optimizer.learning_rate=1e-3",
                                      "initial_gait.step_height=0.05"])
    assert cfg.optimizer.learning_rate == 1e-3
    start = cfg.initial_gait
    assert (start.step_time, start.step_length, start.step_height) == (0.4, 0.16, 0.05)


# ------------------------------------------------------------------- config files
def _alias_bomb(levels: int) -> str:
    lines = ['a0: &a0 ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    for i in range(1, levels):
        refs = ",".join([f"*a{i - 1}"] * 9)
        lines.append(f"a{i}: &a{i} [{refs}]")
    return "\n".join(lines) + "\n"


BAD_FILES = {
    "alias_bomb": (_alias_bomb(9).encode(), "aliases"),
    "alias": (b"x: &x {iterations: 2}\noptimizer: *x\n", "aliases"),
    "duplicate_key": (b"seed: 1\nseed: 2\n", "duplicate key"),
    "utf16": ("seed: 1\n".encode("utf-16"), "not UTF-8"),
    "latin1": ("robot: pl\xe4nar\n".encode("latin-1"), "not UTF-8"),
    "binary": (bytes(range(256)), "not UTF-8"),
    "not_mapping": (b"- 1\n- 2\n", "must hold a mapping"),
    "scalar": (b"42\n", "must hold a mapping"),
    "bad_yaml": (b"seed: [1, 2\n", "not valid YAML"),
    "tab_indent": (b"sim:\n\tduration: 1\n", "not valid YAML"),
    "python_tag": (b"seed: !!python/object/apply:os.system ['touch pwned']\n", "not valid YAML"),
    "deep": (b"[" * 20000 + b"]" * 20000, "config"),
    "huge": (b"# " + b"x" * (yaml_io.MAX_YAML_BYTES + 10) + b"\n", "bytes"),
    "null_bytes": (b"seed: \x00\n", "config"),
    "unknown_section": (b"optimiser: {iterations: 2}\n", "optimiser"),
    "nan_field": (b"objective: {target_speed: .nan}\n", "objective.target_speed"),
    "string_number": (b"seed: 'zero'\n", "seed"),
}


@pytest.mark.parametrize("name", sorted(BAD_FILES))
def test_bad_config_files_are_one_line_exit_2(capsys, tmp_path, monkeypatch, name):
    monkeypatch.chdir(tmp_path)
    content, fragment = BAD_FILES[name]
    path = tmp_path / "cfg.yaml"
    path.write_bytes(content)
    code, err = run_cli(capsys, "optimize", "--config", str(path), "--out", "run")
    assert_clean_error(code, err, fragment)
    assert not (tmp_path / "pwned").exists() and not (tmp_path / "run").exists()


def test_config_path_that_is_missing_or_a_folder(capsys, tmp_path):
    for path in (tmp_path / "missing.yaml", tmp_path):
        code, err = run_cli(capsys, "optimize", "--config", str(path), "--out", str(tmp_path / "r"))
        assert_clean_error(code, err, "does not exist or is not a file")


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.binary(max_size=300))
def test_any_bytes_are_a_config_or_a_config_error(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("fuzz") / "cfg.yaml"
    path.write_bytes(data)
    try:
        assert isinstance(load_optimize_config(path), OptimizeConfig)
    except yaml_io.ConfigError as err:
        assert "\n" not in str(err)


_VALUES = st.recursive(st.none() | st.booleans() | st.integers() | st.floats()
                       | st.text(max_size=8),
                       lambda inner: st.lists(inner, max_size=3)
                       | st.dictionaries(st.text(max_size=8), inner, max_size=3), max_leaves=8)
_KEYS = st.sampled_from(["seed", "devices", "sim.duration", "sim.warmup", "population.size",
                         "initial_gait.step_time", "search_space.bounds.z_base",
                         "randomization.friction", "evaluation.push", "objective.weights",
                         "estimator.name", "optimizer.clip_norm", "robot"])


@settings(max_examples=80, deadline=None)
@given(_KEYS, _VALUES)
def test_any_set_value_is_a_config_or_a_config_error(key, value):
    raw = yaml.safe_dump(value, default_flow_style=True).strip().removesuffix("...").strip()
    try:
        cfg = load_optimize_config(None, [f"{key}={raw}"])
    except yaml_io.ConfigError as err:
        assert "\n" not in str(err)
    else:
        assert isinstance(cfg, OptimizeConfig)


# --------------------------------------------------------------- output folders
def test_out_must_be_a_writable_folder(capsys, tmp_path):
    afile = tmp_path / "afile"
    afile.write_text("keep")
    cases = [("", "empty path"), (str(afile), "is a file"),
             (str(afile / "sub"), "not a writable folder"),
             ("/proc/quad_jax_cannot_write_here", "not a writable folder")]
    for out, fragment in cases:
        code, err = run_cli(capsys, "demo", "--out", out)
        assert_clean_error(code, err, fragment)
    assert afile.read_text() == "keep"


def test_optimize_refuses_a_file_or_empty_out(capsys, tmp_path):
    afile = tmp_path / "afile"
    afile.write_text("keep")
    for out, fragment in (("", "empty path"), (str(afile), "is a file")):
        code, err = run_cli(capsys, "optimize", "--out", out)
        assert_clean_error(code, err, fragment)
    assert afile.read_text() == "keep"


def test_an_existing_run_is_not_overwritten_without_force(capsys, tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    for name in ("summary.json", "best_gait.yaml", "config.yaml"):
        (run / name).write_text(f"old {name}")
    code, err = run_cli(capsys, "optimize", "--out", str(run))
    assert_clean_error(code, err, "already holds a run", "--force", "--resume")
    assert all((run / n).read_text() == f"old {n}" for n in ("summary.json", "config.yaml"))


def test_resume_without_checkpoint_is_an_error(capsys, tmp_path):
    code, err = run_cli(capsys, "optimize", "--resume", "--out", str(tmp_path / "empty"))
    assert_clean_error(code, err, "holds no checkpoint.npz")
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "checkpoint.pkl").write_bytes(b"x")
    code, err = run_cli(capsys, "optimize", "--resume", "--out", str(tmp_path / "old"))
    assert_clean_error(code, err, "could run code")


def test_simulate_refuses_bad_seconds_and_outputs_before_running(capsys, tmp_path):
    afile = tmp_path / "afile"
    afile.write_text("x")
    for seconds in ("1e6", "-1", "nan", "inf", "0"):
        code, err = run_cli(capsys, "simulate", "--seconds", seconds, "--out", str(tmp_path / "s"))
        assert_clean_error(code, err, "--seconds")
    code, err = run_cli(capsys, "simulate", "--seconds", "0.5", "--out", str(afile))
    assert_clean_error(code, err, "is a file")


# ------------------------------------------------------------------- gait files
GOOD_GAIT = {"leg": {"l1": 0.25, "l2": 0.25},
             "gait": {"step_time": 0.4, "step_length": 0.1, "step_height": 0.05, "z_base": 0.45}}
BAD_GAITS = [
    ({"swing": "bezier", "swing_controls": [[float("nan"), 0.5]]}, "swing_controls"),
    ({"swing": "bezier", "swing_controls": [[float("inf"), 0.5]]}, "swing_controls"),
    ({"swing": "bezier", "swing_controls": [[0.1, 0.5] for _ in range(5000)]}, "swing_controls"),
    ({"swing": "bezier", "swing_controls": [[0.1, 0.5, 0.2]]}, "swing_controls"),
    ({"step_time": 1e-9}, "gait.step_time"),
    ({"duty": 1e-6}, "gait.duty"),
    ({"z_base": float("nan")}, "gait.z_base"),
    ({"step_length": 5.0}, "step_length"),
    ({"phase_offset": [0, 0.5, 0.5, 1.5]}, "phase_offset"),
    ({"name": "moonwalk"}, "gait.name"),
]


@pytest.mark.parametrize("change,fragment", BAD_GAITS, ids=[c[1] + str(i) for i, c in
                                                             enumerate(BAD_GAITS)])
def test_bad_gait_files_are_one_line_exit_2(capsys, tmp_path, change, fragment):
    data = {"leg": GOOD_GAIT["leg"], "gait": {**GOOD_GAIT["gait"], **change}}
    path = tmp_path / "gait.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    code, err = run_cli(capsys, "simulate", "--gait", str(path), "--seconds", "0.5",
                        "--out", str(tmp_path / "s"))
    assert_clean_error(code, err, fragment)
    assert not (tmp_path / "s").exists()


# ------------------------------------------------------------------- checkpoints
class _Exploit:
    def __reduce__(self):
        return (Path.touch, (Path(os.environ["QUAD_JAX_PWNED"]),))


def _checkpoint_files(tmp_path) -> dict:
    exploit = pickle.dumps(_Exploit())
    pickled_npz = io.BytesIO()
    np.save(pickled_npz, np.array([_Exploit()], dtype=object), allow_pickle=True)
    zipped = io.BytesIO()
    with zipfile.ZipFile(zipped, "w") as z:
        z.writestr("meta.npy", pickled_npz.getvalue())
        z.writestr("leaf_0000.npy", pickled_npz.getvalue())
    meta_only = io.BytesIO()
    np.savez(meta_only, meta=np.frombuffer(b'{"format": "other"}', np.uint8))
    return {"pickle": exploit, "object_array_npz": zipped.getvalue(), "empty": b"",
            "truncated": zipped.getvalue()[:40], "other_format": meta_only.getvalue(),
            "text": b"hello"}


@pytest.mark.parametrize("kind", ["pickle", "object_array_npz", "empty", "truncated",
                                  "other_format", "text", "directory"])
def test_crafted_checkpoints_are_refused_and_never_executed(capsys, tmp_path, monkeypatch, kind):
    pwned = tmp_path / "pwned"
    monkeypatch.setenv("QUAD_JAX_PWNED", str(pwned))
    run = tmp_path / "run"
    run.mkdir()
    target = run / checkpoint.CHECKPOINT_NAME
    if kind == "directory":
        target.mkdir()
    else:
        target.write_bytes(_checkpoint_files(tmp_path)[kind])
    code, err = run_cli(capsys, "optimize", "--resume", "--set", "optimizer.iterations=2",
                        "--set", "output.video=false", "--out", str(run))
    assert_clean_error(code, err, "checkpoint")
    assert not pwned.exists()
    assert sorted(p.name for p in run.iterdir()) == [checkpoint.CHECKPOINT_NAME]


def test_checkpoint_round_trip_and_mismatch(tmp_path):
    state = {"a": np.arange(3.0, dtype=np.float32), "b": (np.int32(4), 2.5)}
    history = [{"iteration": 1, "value": float("nan"), "best": float("inf")}]
    path = checkpoint.save(tmp_path / "c.npz", {"seed": 0}, state, history)
    loaded, hist = checkpoint.load(path, {"seed": 0}, state)
    np.testing.assert_array_equal(loaded["a"], state["a"])
    assert float(loaded["b"][1]) == 2.5 and hist[0]["iteration"] == 1
    assert np.isnan(hist[0]["value"]) and hist[0]["best"] == float("inf")
    with pytest.raises(checkpoint.CheckpointError, match="differs in seed"):
        checkpoint.load(path, {"seed": 1}, state)
    with pytest.raises(checkpoint.CheckpointError, match="array 0 is float32"):
        checkpoint.load(path, {"seed": 0}, {"a": np.zeros(4, np.float32), "b": (0, 0.0)})
    assert [p.name for p in tmp_path.iterdir()] == ["c.npz"]


# ------------------------------------------------------- atomic writes, strict JSON
def test_a_failed_write_keeps_the_old_file_and_leaves_no_temp(tmp_path, monkeypatch):
    path = tmp_path / "summary.json"
    files.write_json(path, {"v": 1})

    def full_disk(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", full_disk)
    with pytest.raises(OSError):
        files.write_json(path, {"v": 2})
    assert json.loads(path.read_text()) == {"v": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]


def test_json_outputs_are_strict():
    text = files.strict_json({"a": float("nan"), "b": [float("inf"), 1.0], "c": {"d": -np.inf}})
    assert json.loads(text) == {"a": None, "b": [None, 1.0], "c": {"d": None}}
    assert "NaN" not in text and "Infinity" not in text


def test_an_os_error_in_a_command_is_one_line(capsys, monkeypatch, tmp_path):
    import quad_jax.jobs.demo

    def disk_full(*args, **kwargs):
        raise OSError(28, "No space left on device", str(tmp_path / "x.png"))

    monkeypatch.setattr(quad_jax.jobs.demo, "run_seed_demo", disk_full)
    code, err = run_cli(capsys, "demo", "--out", str(tmp_path))
    assert_clean_error(code, err, "No space left on device", "x.png")


def test_a_written_config_reads_back_as_the_same_config(tmp_path):
    from quad_jax.opt.config import dump_config

    for source in (None, Path(__file__).resolve().parents[1] / "configs" / "optimize_trot_go1.yaml"):
        cfg = load_optimize_config(source, ["devices=2"])
        path = dump_config(cfg, tmp_path / "config.yaml")
        assert load_optimize_config(path) == cfg


def test_runs_that_cannot_fit_in_memory_are_refused_before_compiling(capsys, tmp_path,
                                                                       monkeypatch):
    code, err = run_cli(capsys, "optimize", "--set", "population.size=4096", "--set",
                        "randomization.num_models=1024", "--out", str(tmp_path / "big"))
    assert_clean_error(code, err, "a training step (4194304 rollouts", "GiB")
    monkeypatch.setenv("QUAD_JAX_MEMORY_LIMIT", "1000")
    code, err = run_cli(capsys, "optimize", "--out", str(tmp_path / "small"))
    assert_clean_error(code, err, "needs about", "lower population.size")
    assert not (tmp_path / "big").exists() and not (tmp_path / "small").exists()


# ------------------------------------------------------------------- robot specs
def _robot_spec(tmp_path, edit=None, xml_edit=None, raw: bytes | None = None) -> Path:
    spec = yaml.safe_load((ROBOTS / "planar.yaml").read_text())
    xml = (ROBOTS / "planar.xml").read_text()
    if xml_edit is not None:
        xml = xml_edit(xml)
    (tmp_path / "planar.xml").write_text(xml)
    if edit is not None:
        edit(spec)
    path = tmp_path / "robot.yaml"
    path.write_bytes(raw if raw is not None else yaml.safe_dump(spec).encode())
    return path


def _set(path: str, value):
    def edit(spec):
        node = spec
        *parents, last = path.split(".")
        for p in parents:
            node = node[p]
        node[last] = value
    return edit


def _replicate_bomb(xml: str) -> str:
    bomb = ('<replicate count="1000"><replicate count="1000"><geom type="sphere" size="0.01"/>'
            '</replicate></replicate>')
    return xml.replace("</worldbody>", bomb + "</worldbody>", 1)


BAD_ROBOTS = {
    "nan_z_base": (dict(edit=_set("nominal.z_base", float("nan"))), "nominal.z_base"),
    "nan_hip": (dict(edit=lambda s: s["legs"]["FR"].__setitem__(
        "hip_position", [float("nan"), -0.15, 0.0])), "hip_position"),
    "huge_kp": (dict(edit=_set("pd_gains.kp", 1e12)), "pd_gains.kp"),
    "negative_kd": (dict(edit=_set("pd_gains.kd", -1.0)), "pd_gains.kd"),
    "coarse_timestep": (dict(edit=_set("timestep", 0.05)), "timestep"),
    "alias": (dict(raw=b"a: &a planar\nname: *a\n"), "aliases"),
    "utf16": (dict(raw="name: planar\n".encode("utf-16")), "not UTF-8"),
    "replicate_bomb": (dict(xml_edit=_replicate_bomb), "replicate"),
    "cannot_stand": (dict(edit=_set("pd_gains.kp", 0.01)), "does not stand"),
}


@pytest.mark.parametrize("name", sorted(BAD_ROBOTS))
def test_bad_robot_specs_are_one_line_exit_2(capsys, tmp_path, name):
    kwargs, fragment = BAD_ROBOTS[name]
    spec = _robot_spec(tmp_path, **kwargs)
    code, err = run_cli(capsys, "simulate", "--robot", str(spec), "--seconds", "0.5",
                        "--no-video", "--out", str(tmp_path / "s"))
    assert_clean_error(code, err, fragment)
    assert not (tmp_path / "s").exists()


def test_gradients_through_a_solver_of_several_iterations_is_one_line_exit_2(capsys, tmp_path):
    spec = _robot_spec(tmp_path, edit=_set("prepare_for_mjx", False),
                       xml_edit=lambda xml: xml.replace('iterations="1"', 'iterations="4"', 1))
    code, err = run_cli(capsys, "optimize", "--robot", str(spec), "--out", str(tmp_path / "o"))
    # the robot's warning about its slow settings comes first, then the one-line error
    last = err.strip().splitlines()[-1]
    assert code == 2 and "Traceback" not in err
    assert last.startswith("quad-jax optimize: error: estimator.name = 'first_order'")
    assert "has 4" in last and "prepare_for_mjx: true" in last


@pytest.mark.parametrize("argv", [["simulate", "--seconds", "abc", "--out", "x"], ["optimize"],
                                  ["frobnicate"], ["optimize", "--out", "x", "--bogus"],
                                  ["simulate", "--swing", "zigzag", "--out", "x"]])
def test_usage_errors_are_one_line(capsys, argv):
    code, err = run_cli(capsys, *argv)
    assert_clean_error(code, err, "error:")
