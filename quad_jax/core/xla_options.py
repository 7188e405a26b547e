"""XLA compiler options for the jitted MJX rollouts.

On CPU, XLA's legacy elemental emitters (``xla_cpu_use_fusion_emitters=False``)
compile an MJX rollout about 2x faster than its default fusion emitters and run
the forward pass about as fast; a rollout's ``value_and_grad`` compiles 1.4-3.5x
faster but runs a little slower (0.93-1.21x as fast, median 0.95x, in five
measurements; ``experiments/bench_compile.py`` and ``bench_gradient.py`` measure both).
So by default (``QUAD_JAX_XLA_EMITTERS=auto``) functions that only evaluate
rollouts get the legacy emitters and functions that differentiate through MJX
keep XLA's defaults (the fastest runs); ``legacy`` or ``default`` use one choice
everywhere (``legacy`` suits short runs on an empty compilation cache). Values
differ between the two only by float rounding.

On CPU, XLA also hands groups of elementwise operations and small dot products
to the YNNPACK library ("YNN fusions", on by default in jaxlib 0.10). For MJX's
many tiny batched operations those library calls are slower than XLA's own
loops: an ``mjx.step`` of the ``planar`` robot at batch 256-1024 took about 25 %
less time without them (``experiments/bench_rollout.py`` times both), and a later
jaxlib miscompiles some YNN fusions on CPU. So they are off for every function
compiled here (``QUAD_JAX_XLA_YNN=on`` keeps XLA's choice).

Where the backend is not a CPU, or this XLA lacks an option, that option is not set.
"""

from __future__ import annotations

import functools
import os

ENV_VAR = "QUAD_JAX_XLA_EMITTERS"
CHOICES = ("auto", "legacy", "default")
LEGACY_CPU_EMITTERS = {"xla_cpu_use_fusion_emitters": False}
YNN_ENV_VAR = "QUAD_JAX_XLA_YNN"
YNN_CHOICES = ("off", "on")
NO_YNN_FUSIONS = {"xla_cpu_experimental_ynn_fusion_type": ""}  # empty list: none


def _env_choice(var: str, choices: tuple, default: str) -> str:
    choice = os.environ.get(var, default).strip().lower() or default
    if choice not in choices:
        raise ValueError(f"{var} = {os.environ[var]!r} is not one of {', '.join(choices)}")
    return choice


def emitter_choice() -> str:
    """``$QUAD_JAX_XLA_EMITTERS`` (``auto`` when unset), checked."""
    return _env_choice(ENV_VAR, CHOICES, "auto")


def ynn_choice() -> str:
    """``$QUAD_JAX_XLA_YNN`` (``off`` when unset), checked."""
    return _env_choice(YNN_ENV_VAR, YNN_CHOICES, "off")


@functools.cache
def _cpu_option_available(backend: str, name: str, value) -> bool:
    import jax

    if backend != "cpu":
        return False
    try:  # an XLA without the option rejects it at compile time
        jax.jit(lambda x: x + 1, compiler_options={name: value}).lower(0.0).compile()
    except Exception:  # noqa: BLE001 - any rejection means: leave XLA's defaults
        return False
    return True


def _available(options: dict, backend: str) -> dict:
    return {k: v for k, v in options.items() if _cpu_option_available(backend, k, v)}


def compiler_options(differentiates: bool = False, choice: str | None = None,
                     ynn: str | None = None) -> dict | None:
    """Options for ``jax.jit(..., compiler_options=...)``, or None for XLA's defaults.

    Args:
      differentiates: whether the function differentiates through MJX (its
        backward pass runs faster with XLA's default emitters).
      choice: emitters, one of :data:`CHOICES`; default ``$QUAD_JAX_XLA_EMITTERS``.
      ynn: YNN fusions, one of :data:`YNN_CHOICES`; default ``$QUAD_JAX_XLA_YNN``.
    """
    import jax

    choice = emitter_choice() if choice is None else choice
    if choice not in CHOICES:
        raise ValueError(f"emitter choice {choice!r} is not one of {', '.join(CHOICES)}")
    legacy = choice == "legacy" or (choice == "auto" and not differentiates)
    ynn = ynn_choice() if ynn is None else ynn
    if ynn not in YNN_CHOICES:
        raise ValueError(f"YNN choice {ynn!r} is not one of {', '.join(YNN_CHOICES)}")
    wanted = dict(NO_YNN_FUSIONS) if ynn == "off" else {}
    if legacy:
        wanted.update(LEGACY_CPU_EMITTERS)
    return _available(wanted, jax.default_backend()) or None


def jit(fun, *, differentiates: bool = False, choice: str | None = None,
        ynn: str | None = None, **jit_kwargs):
    """``jax.jit(fun, **jit_kwargs)`` with :func:`compiler_options`.

    Call it after the JAX devices are set up (it queries the default backend).
    """
    import jax

    return jax.jit(fun, compiler_options=compiler_options(differentiates, choice, ynn),
                   **jit_kwargs)
