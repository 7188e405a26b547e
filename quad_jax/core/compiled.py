"""One cache of compiled functions, kept per owner (a Simulator, an optimiser).

A compiled function depends on static structure that its owner holds, so it is
built once per owner and key and dropped together with the owner (weak keys):
a second call with new values does not recompile, and a discarded Simulator
does not keep its executables alive.
"""

from __future__ import annotations

import weakref
from typing import Callable, Hashable

_CACHE: "weakref.WeakKeyDictionary[object, dict]" = weakref.WeakKeyDictionary()


def cached(owner, key: Hashable, build: Callable[[], object]):
    """``build()`` the first time ``(owner, key)`` is asked for, the same object after."""
    per_owner = _CACHE.setdefault(owner, {})
    if key not in per_owner:
        per_owner[key] = build()
    return per_owner[key]


def is_cached(owner, key: Hashable) -> bool:
    """Whether :func:`cached` holds ``(owner, key)``."""
    return key in _CACHE.get(owner, {})
