"""Progress messages on the console, printed so that a tqdm progress bar stays intact."""

from __future__ import annotations

from tqdm.auto import tqdm


def say(enabled: bool, message: str) -> None:
    """Print ``message`` (above any active progress bar) when ``enabled``."""
    if enabled:
        tqdm.write(message)
