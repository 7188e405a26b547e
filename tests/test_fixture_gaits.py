"""Third-party quadrupeds (Menagerie Go2, ANYmal C, Playground Go1) stand and trot
through quad_jax's controller (planner -> IK -> PD + feed-forward), stepped natively.

The models are test fixtures in ../shared/fixtures/menagerie; tests skip without them.
"""

from pathlib import Path

import pytest

from quad_jax.sim.native import native_rollout
from quad_jax.robot.loader import load_robot
from quad_jax.sim.rollout import SimConfig, Simulator, stand_still_gait

SPECS = Path(__file__).resolve().parent / "fixture_specs"
MENAGERIE = Path(__file__).resolve().parents[2] / "shared" / "fixtures" / "menagerie"
FIXTURES = {"go2": "go2_scene.xml", "anymal_c": "anymal_c_scene.xml",
            "go1_playground": "go1_scene.xml"}


@pytest.mark.parametrize("name", sorted(FIXTURES))
def test_fixture_stands_and_trots_through_our_controller(name):
    if not (MENAGERIE / FIXTURES[name]).is_file():
        pytest.skip(f"fixture {MENAGERIE / FIXTURES[name]} absent")
    sim = Simulator(load_robot(SPECS / f"{name}.yaml"), SimConfig(duration=3.0, warmup=1.0))
    _, stand = native_rollout(sim, stand_still_gait(sim))
    assert stand["fell"] == 0.0
    assert abs(stand["distance"]) < 0.05
    assert stand["roll_rms"] < 0.05 and stand["pitch_rms"] < 0.05
    _, trot = native_rollout(sim, sim.default_gait(step_time=0.3, step_length=0.14,
                                                   step_height=0.06))
    assert trot["fell"] == 0.0
    assert trot["mean_forward_velocity"] > 0.3
    assert trot["roll_rms"] < 0.2 and trot["pitch_rms"] < 0.2
