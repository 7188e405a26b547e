"""Clean stops of a long run on SIGINT (Ctrl-C) or SIGTERM.

A :class:`StopGuard` replaces the handlers of :data:`STOP_SIGNALS` while a run is
inside it and restores the previous ones when it leaves. The run *commits*, at
every point where it could stop cleanly (after each iteration, between the final
phases), a writer: a function that writes what a stop at that point leaves behind
(checkpoint, best gait, summary) from data already computed, without JAX.

On the first signal the run stops at its next :meth:`StopGuard.check`: the guard
calls the committed writer there and raises :class:`~quad_jax.core.errors.RunInterrupted`.
A blocking computation (an XLA call, a compilation) does not return to Python to
notice the signal, so a watcher thread reads the signal from a wakeup socket
(written by the C-level handler the moment the signal arrives): if the run has not
reached a check :data:`STOP_GRACE_S` after the first signal, or on a second signal,
the watcher calls the committed writer itself, prints one line and ends the process
with ``os._exit(128 + signal)``. Every file is written atomically, so either path
leaves complete files.
"""

from __future__ import annotations

import os
import signal
import socket
import sys
import threading
from typing import Callable

from quad_jax.core.errors import RunInterrupted

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)

STOP_GRACE_S = 3.0
"""Seconds a run may take, after the first stop signal, to reach its next check; past
them the watcher writes the last committed outputs and ends the process (the whole stop
then takes this plus the writing, well within 5 s)."""

# A writer: (signal number) -> the one-line message of the stop (what it wrote, where).
Writer = Callable[[int], str]


class StopGuard:
    """Handlers of SIGINT/SIGTERM for one run (a context manager; see the module doc).

    Outside the main thread no handler can be installed; the guard then does nothing
    and a signal acts as it would without it.

    Args:
      label: prefix of the line the watcher prints, e.g. ``"quad-jax optimize"``.
      enabled: False: install nothing (the guard never stops anything).
      grace_s: see :data:`STOP_GRACE_S` (None: that value).
    """

    def __init__(self, label: str, enabled: bool = True, grace_s: float | None = None):
        self.label = label
        self.enabled = enabled
        self.grace_s = STOP_GRACE_S if grace_s is None else grace_s
        self.signum: int | None = None  # the first stop signal received
        self._writer: Writer | None = None
        self._lock = threading.Lock()
        self._stopping = False  # a stop (by check or by the watcher) is writing
        self._previous: dict = {}
        self._old_wakeup = -1
        self._sockets = None
        self._thread = None

    # ------------------------------------------------------------- install
    def __enter__(self) -> "StopGuard":
        if not self.enabled or threading.current_thread() is not threading.main_thread():
            return self
        for signum in STOP_SIGNALS:
            previous = signal.getsignal(signum)
            if previous is not signal.SIG_IGN:  # an ignored signal stays ignored
                self._previous[signum] = previous
                signal.signal(signum, self._handler)
        reader, writer = socket.socketpair()
        writer.setblocking(False)
        self._sockets = (reader, writer)
        self._old_wakeup = signal.set_wakeup_fd(writer.fileno(), warn_on_full_buffer=False)
        self._thread = threading.Thread(target=self._watch, name="quad_jax-stop", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        if self._sockets is None:
            return
        signal.set_wakeup_fd(self._old_wakeup)
        for signum, previous in self._previous.items():
            signal.signal(signum, previous)
        reader, writer = self._sockets
        writer.setblocking(True)
        writer.send(b"\0")  # wakes the watcher, which then ends
        self._thread.join(timeout=5.0)
        reader.close()
        writer.close()
        self._sockets = None

    def _handler(self, signum, frame) -> None:
        """The Python-level handler: remember the signal (the watcher acts on it)."""
        if self.signum is None:
            self.signum = signum

    # ----------------------------------------------------------------- run
    @property
    def requested(self) -> bool:
        """Whether a stop signal has arrived."""
        return self.signum is not None

    def commit(self, writer: Writer | None) -> None:
        """Set what a stop from now on writes (None: nothing, the outputs are complete)."""
        with self._lock:
            self._writer = writer

    def check(self) -> None:
        """Stop here if a signal has arrived: write the committed outputs and raise.

        Raises:
          RunInterrupted: with the writer's message and the signal number.
        """
        if self.signum is None:
            return
        with self._lock:
            self._stopping = True
            message = self._writer(self.signum) if self._writer else "interrupted"
        raise RunInterrupted(message, self.signum)

    # ------------------------------------------------------------- watcher
    def _watch(self) -> None:
        """Read signal numbers from the wakeup socket; stop the process when due."""
        reader = self._sockets[0]
        received = 0
        while True:
            reader.settimeout(self.grace_s if received == 1 else None)
            try:
                data = reader.recv(64)
            except socket.timeout:  # the run did not reach a check in time
                self._stop_now()
                continue
            except OSError:
                return
            if not data or b"\0" in data:
                return
            for byte in data:
                if byte in STOP_SIGNALS:
                    received += 1
                    if self.signum is None:
                        self.signum = byte
            if received >= 2:
                self._stop_now()

    def _stop_now(self) -> None:
        """Write the committed outputs, print one line and end the process.

        A stop already writing in the main thread is left to finish (and to raise).
        """
        if not self._lock.acquire(timeout=self.grace_s):
            os._exit(128 + self.signum)  # the main thread holds the lock: a hung write
        if self._stopping:
            self._lock.release()
            return
        self._stopping = True
        message = "interrupted"
        try:
            if self._writer is not None:
                message = self._writer(self.signum)
        except Exception as err:  # noqa: BLE001 - the process ends; say why in one line
            message = f"interrupted; writing the outputs failed: {type(err).__name__}: {err}"
        sys.stdout.flush()
        sys.stderr.write(f"\n{self.label}: {message}\n")
        sys.stderr.flush()
        os._exit(128 + self.signum)
