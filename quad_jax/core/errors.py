"""The project's error types: what the command line reports in one line, and how.

- :class:`ConfigError` (and its subclasses): bad input, exit code 2. The message
  names the file or option, the field, the value and what is allowed.
- :class:`RunFailed`: the work ran but produced no usable result (a non-finite
  verification, a robot that cannot stand), exit code 1.
- :class:`RunInterrupted`: a run stopped by SIGINT or SIGTERM after writing what it
  had (a :class:`KeyboardInterrupt`, so ``except Exception`` does not swallow it),
  exit code ``128 + signal`` (130 for Ctrl-C, 143 for SIGTERM).
"""

from __future__ import annotations


class ConfigError(ValueError):
    """Bad input (a file or a command-line value); the message names file, field, value, rule."""


class RunFailed(RuntimeError):
    """A run or simulation finished without a usable (finite, standing) result."""


class RunInterrupted(KeyboardInterrupt):
    """A run stopped by a signal; the message says what it wrote and how to continue.

    Attributes:
      signum: the signal that stopped it.
      exit_code: ``128 + signum``, the shell's code of a process ended by that signal.
    """

    def __init__(self, message: str, signum: int):
        super().__init__(message)
        self.signum = signum
        self.exit_code = 128 + signum
