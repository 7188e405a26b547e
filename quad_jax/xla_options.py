"""XLA compiler options for the jitted MJX rollouts.

On CPU, XLA's legacy elemental emitters (``xla_cpu_use_fusion_emitters=False``)
compile an MJX rollout about 2x faster than its default fusion emitters and run
the forward pass about as fast; a rollout's ``value_and_grad`` compiles 1.4-3.5x
faster but runs a little slower (0.93-1.21x as fast, median 0.95x, in five
measurements; ``experiments/bench_rollout.py`` measures both side by side).
So by default (``QUAD_JAX_XLA_EMITTERS=auto``) functions that only evaluate
rollouts get the legacy emitters and functions that differentiate through MJX
keep XLA's defaults (the fastest runs); ``legacy`` or ``default`` use one choice
everywhere (``legacy`` suits short runs on an empty compilation cache). Values
differ between the two only by float rounding.

Where the backend is not a CPU, or this XLA lacks the option, no options are set.
"""

from __future__ import annotations

import functools
import os

ENV_VAR = "QUAD_JAX_XLA_EMITTERS"
CHOICES = ("auto", "legacy", "default")
LEGACY_CPU_EMITTERS = {"xla_cpu_use_fusion_emitters": False}


def emitter_choice() -> str:
    """``$QUAD_JAX_XLA_EMITTERS`` (``auto`` when unset), checked."""
    choice = os.environ.get(ENV_VAR, "auto").strip().lower() or "auto"
    if choice not in CHOICES:
        raise ValueError(f"{ENV_VAR} = {os.environ[ENV_VAR]!r} is not one of "
                         f"{', '.join(CHOICES)}")
    return choice


@functools.cache
def _legacy_emitters_available(backend: str) -> bool:
    import jax

    if backend != "cpu":
        return False
    try:  # an XLA without the option rejects it at compile time
        jax.jit(lambda x: x + 1, compiler_options=LEGACY_CPU_EMITTERS).lower(0.0).compile()
    except Exception:  # noqa: BLE001 - any rejection means: leave XLA's defaults
        return False
    return True


def compiler_options(differentiates: bool = False, choice: str | None = None) -> dict | None:
    """Options for ``jax.jit(..., compiler_options=...)``, or None for XLA's defaults.

    Args:
      differentiates: whether the function differentiates through MJX (its
        backward pass runs faster with XLA's default emitters).
      choice: one of :data:`CHOICES`; default ``$QUAD_JAX_XLA_EMITTERS``.
    """
    import jax

    choice = emitter_choice() if choice is None else choice
    if choice not in CHOICES:
        raise ValueError(f"emitter choice {choice!r} is not one of {', '.join(CHOICES)}")
    legacy = choice == "legacy" or (choice == "auto" and not differentiates)
    if legacy and _legacy_emitters_available(jax.default_backend()):
        return dict(LEGACY_CPU_EMITTERS)
    return None


def jit(fun, *, differentiates: bool = False, choice: str | None = None, **jit_kwargs):
    """``jax.jit(fun, **jit_kwargs)`` with :func:`compiler_options`.

    Call it after the JAX devices are set up (it queries the default backend).
    """
    import jax

    return jax.jit(fun, compiler_options=compiler_options(differentiates, choice),
                   **jit_kwargs)
