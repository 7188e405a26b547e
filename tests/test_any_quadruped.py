"""experiments/any_quadruped.py and bench_robot_models.py: the robot variants they build.

The Menagerie models are test fixtures in ../shared/fixtures/menagerie; tests skip without
them. The optimisation runs themselves take minutes per robot and are not run here.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from quad_jax.robot.loader import load_robot

MENAGERIE = Path(__file__).resolve().parents[2] / "shared" / "fixtures" / "menagerie"
needs_go2 = pytest.mark.skipif(not (MENAGERIE / "go2_scene.xml").is_file(),
                               reason="Menagerie fixtures absent")


@needs_go2
def test_go2_mapped_needs_the_mapping_and_the_preparation(tmp_path, load_experiment):
    module = load_experiment("any_quadruped")
    robot = load_robot(module._go2_mapped(tmp_path))
    s = robot.spec
    assert s.joint_sign[:3] == (1, 1, -1)
    assert s.joint_offset[1] == pytest.approx(-module.TILT, abs=1e-6)
    assert robot.fk_error < 1e-5
    assert any("elliptic -> pyramidal" in c for c in robot.prepared)
    assert any("iterations 100 -> 1" in c for c in robot.prepared)
    # Go2's impratio of 100 was chosen with pyramidal cones (its MJX variant): kept there;
    # with the cones switched from elliptic it goes to 1.
    assert "impratio 100 -> 1 (with the pyramidal cones)" in robot.prepared
    assert robot.mj_model.opt.impratio == 1.0
    reference_robot = load_robot(module._fixture_spec("go2"))
    assert reference_robot.mj_model.opt.impratio == 100.0
    reference = reference_robot.spec
    assert s.nominal_z_base == pytest.approx(reference.nominal_z_base, abs=1e-6)


def test_a_failed_run_is_recorded_with_its_error(tmp_path, load_experiment, monkeypatch):
    module = load_experiment("any_quadruped")
    spec = tmp_path / "bad.yaml"
    spec.write_text("mjcf: nowhere.xml\nlegs: {}\n")
    record = module.run_one("bad", spec, tmp_path / "bad", dict(__import__("os").environ), [])
    assert record["exit_code"] == 2 and "bad.yaml" in record["error"]
    assert "meets_targets" not in record
    json.dumps(record)


@needs_go2
def test_bench_variants_load_prepared_and_as_they_are(tmp_path, load_experiment):
    module = load_experiment("bench_robot_models")
    native = module._native_variant(module.SPECS / "go2.yaml", tmp_path)
    prepared, kept = load_robot(native), load_robot(module._unprepared(native, tmp_path, "n"))
    m = kept.mj_model
    assert kept.prepared == () and m.opt.iterations == 100 and m.opt.timestep == 0.002
    assert sum(bool(m.geom_contype[g]) for g in range(m.ngeom)) > 20
    assert prepared.mj_model.opt.iterations == 1


# Menagerie quadrupeds beyond Go2 and ANYmal C, each from a spec naming only legs and feet
# (fixtures/menagerie/specs): their mappings differ (Barkour's rotated joint frames and
# mirrored abduction axes, Spot's and ANYmal B's knee offsets, ANYmal B's base turned
# 180 degrees, joint orders other than FR FL RR RL).
MORE_MENAGERIE = ("a1", "go1_menagerie", "spot", "barkour_vb", "anymal_b")


@pytest.mark.parametrize("name", MORE_MENAGERIE)
def test_more_menagerie_quadrupeds_load_map_and_stand(name):
    from quad_jax.opt.start_gait import with_stable_timestep
    from quad_jax.robot.standing import stand_test

    spec = MENAGERIE / "specs" / f"{name}.yaml"
    if not spec.is_file():
        pytest.skip(f"fixture {spec} absent")
    robot = load_robot(spec)
    assert robot.fk_error < 1e-5
    hips = [robot.spec.hip_positions[i] for i in range(4)]
    assert hips[0][0] > 0 > hips[2][0] and hips[0][1] < 0 < hips[1][1]  # FR front right
    assert stand_test(robot)["problem"] is None
    # Spot's starting trot diverges at 0.004 s with one solver iteration; the others' does not
    assert with_stable_timestep(robot).spec.timestep == (0.003 if name == "spot" else 0.004)
