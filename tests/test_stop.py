"""Short runs are short, stops are clean: signals, the selection budget, ``--quick``."""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from pathlib import Path

import pytest

from quad_jax.core import stop
from quad_jax.cli import build_parser, main
from quad_jax.core.errors import RunInterrupted
from quad_jax.jobs.optimize import SELECTION_SHARE, plan_selection
from quad_jax.opt.config import QUICK_OVERRIDES, load_optimize_config

ROOT = Path(__file__).resolve().parents[1]

# A tiny run (as tests/test_optimize.py's) with a small selection and verification.
TINY_RUN = [
    "sim.duration=0.6", "sim.warmup=0.2", "population.size=2", "randomization.num_models=1",
    "estimator.name=zeroth_order", "estimator.num_pairs=1", "estimator.sigma=0.2",
    "optimizer.learning_rate=0.3", "optimizer.schedule=constant", "optimizer.iterations=6",
    "initial_gait.step_time=0.5", "initial_gait.step_length=0.06", "objective.target_speed=0.6",
    "checkpoint_every=2", "population.select_every=2", "population.select_fraction=0.5",
    "randomization.push=null", "evaluation.num_rollouts=2", "evaluation.seconds=0.8",
    "evaluation.selection_models=1", "evaluation.selection_seconds=0.8",
    "evaluation.push.start=[0.2, 0.3]", "evaluation.native=false", "output.plots=false",
]


# ------------------------------------------------------------ selection budget
def test_the_default_jobs_keep_their_selection():
    for path in (None, ROOT / "configs" / "optimize_trot_go1.yaml"):
        cfg = load_optimize_config(path, [])
        training = cfg.optimizer.iterations * cfg.population.size  # first order: 1 each
        plan = plan_selection(cfg, training)
        ev = cfg.evaluation
        assert plan.reduced is None and plan.count is None
        assert (plan.candidates, plan.models) == (cfg.population.size + ev.selection_archive,
                                                 ev.selection_models)


def test_a_short_run_gets_a_selection_within_its_training_rollouts():
    cfg = load_optimize_config(None, ["optimizer.iterations=4"])
    # 4 x 16 rollouts of 3 s = 192 rollout-s: 38 selection rollouts of 5 s, 2 per candidate
    plan = plan_selection(cfg, 64)
    assert (plan.candidates, plan.models, plan.rollouts) == (17, 2, 34)
    assert plan.reduced == "models 8 -> 2 (of 17 candidates)" and plan.count == 17
    for rollouts in (1, 5, 20, 64, 200, 1000):
        p = plan_selection(cfg, rollouts)
        assert p.rollouts * p.seconds <= SELECTION_SHARE * rollouts * cfg.sim.duration + 1e-9
    # 5 rollouts of 3 s allow 3 of 5 s: the 3 best candidates by training value, 1 model
    few = plan_selection(cfg, 5)
    assert (few.candidates, few.models, few.rollouts, few.count) == (3, 1, 3, 3)
    # too little for two candidates: the best training candidate, unscored
    one = plan_selection(cfg, 1)
    assert (one.candidates, one.rollouts) == (1, 0)


# --------------------------------------------------------------------- --quick
def test_quick_applies_its_overrides_below_set():
    cfg = load_optimize_config(None, [], quick=True).model_dump()
    for key, value in QUICK_OVERRIDES.items():
        node = cfg
        for part in key.split("."):
            node = node[part] if node is not None else None
        assert node == value, key
    assert load_optimize_config(None, ["optimizer.iterations=7"],
                                quick=True).optimizer.iterations == 7
    # a config file's robot and estimator are kept
    go1 = load_optimize_config(ROOT / "configs" / "optimize_trot_go1.yaml", [], quick=True)
    assert (go1.robot, go1.estimator.name, go1.population.size) == ("go1", "first_order", 4)
    args = build_parser().parse_args(["optimize", "--quick", "--out", "x"])
    assert args.quick and not build_parser().parse_args(["optimize", "--out", "x"]).quick


# ------------------------------------------------------------------ the guard
@pytest.fixture(autouse=True)
def sigint_not_ignored():
    """A shell starts background jobs with SIGINT ignored, and the guard rightly leaves an
    ignored signal ignored; these tests need SIGINT delivered as in a terminal."""
    previous = signal.getsignal(signal.SIGINT)
    if previous is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def test_the_guard_stops_at_a_check_and_restores_the_handlers():
    before = {s: signal.getsignal(s) for s in stop.STOP_SIGNALS}
    wakeup = signal.set_wakeup_fd(-1)
    signal.set_wakeup_fd(wakeup)
    written = []
    with pytest.raises(RunInterrupted) as caught:
        with stop.StopGuard("test", grace_s=60.0) as guard:
            assert all(signal.getsignal(s) == guard._handler for s in stop.STOP_SIGNALS)
            guard.commit(lambda signum: written.append(signum) or "stopped cleanly")
            guard.check()  # no signal yet: nothing happens
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)  # the handler runs between bytecodes
            assert guard.requested
            guard.check()
    assert caught.value.exit_code == 130 and str(caught.value) == "stopped cleanly"
    assert written == [signal.SIGINT]
    assert {s: signal.getsignal(s) for s in stop.STOP_SIGNALS} == before
    assert signal.set_wakeup_fd(wakeup) == wakeup  # the wakeup fd was restored too
    with stop.StopGuard("test", enabled=False):
        assert signal.getsignal(signal.SIGINT) == before[signal.SIGINT]


@pytest.mark.slow
def test_ctrl_c_mid_run_writes_a_resumable_folder(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(stop, "STOP_GRACE_S", 300.0)  # the clean path, never os._exit
    out = tmp_path / "run"
    args = ["optimize", "--out", str(out)]
    for item in TINY_RUN:
        args += ["--set", item]
    before = signal.getsignal(signal.SIGINT)

    def interrupt_after_first_checkpoint():
        while not (out / "checkpoint.npz").exists():
            time.sleep(0.02)
        os.kill(os.getpid(), signal.SIGINT)

    threading.Thread(target=interrupt_after_first_checkpoint, daemon=True).start()
    assert main(args) == 130
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if "interrupted" in line]
    assert len(lines) == 1 and "Traceback" not in err, err
    assert "interrupted by SIGINT after" in lines[0] and "--resume" in lines[0]
    assert signal.getsignal(signal.SIGINT) is before
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["interrupted"]["signal"] == "SIGINT"
    assert 2 <= summary["iterations"] < 6 and "evaluation" not in summary
    assert summary["rollouts"] == summary["iterations"] * 6  # 2 candidates x (2 x 1 pair + 1)
    assert (out / "best_gait.yaml").exists() and summary["best_gait"] is not None
    assert main(args) == 2  # the folder holds a run: refused without --resume
    assert main(args + ["--resume"]) == 0
    done = json.loads((out / "summary.json").read_text())
    assert done["status"] == "ok" and done["iterations"] == 6
    assert done["selection"]["rollouts"] == 3  # 3 candidates on 1 model
    assert signal.getsignal(signal.SIGINT) is before
