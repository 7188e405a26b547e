"""The results folder of an optimisation run: the files that mark a run
(:data:`RESULT_FILES`), the check before a run writes there (refuse to overwrite without
``--force``, or to resume without a checkpoint), and clearing a previous run.
"""

from __future__ import annotations

from pathlib import Path

from quad_jax.core.errors import ConfigError
from quad_jax.opt.optimizer import CHECKPOINT_NAME


RESULT_FILES = ("config.yaml", "summary.json", "best_gait.yaml", "history.csv",
                "history.json", CHECKPOINT_NAME, "checkpoint.pkl")


def check_run_folder(out_dir: Path, resume: bool, force: bool) -> None:
    """Refuse to overwrite a run without ``force``, or to resume one without a checkpoint.

    Raises:
      ConfigError: naming the folder, what it holds and the options that apply.
    """
    shown = repr(str(out_dir))
    if resume:
        if not (out_dir / CHECKPOINT_NAME).is_file():
            legacy = " (checkpoint.pkl files are not read: loading them could run code)" \
                if (out_dir / "checkpoint.pkl").exists() else ""
            raise ConfigError(f"--resume: {shown} holds no {CHECKPOINT_NAME}{legacy}; "
                              "run without --resume to start afresh")
        return
    found = [name for name in RESULT_FILES if (out_dir / name).exists()]
    if found and not force:
        raise ConfigError(f"--out {shown} already holds a run ({', '.join(found)}); use "
                          "--resume to continue it, --force to overwrite it, or another --out")


def _clear_previous_run(out_dir: Path) -> None:
    for name in RESULT_FILES:
        (out_dir / name).unlink(missing_ok=True)
