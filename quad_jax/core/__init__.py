"""Shared services at the bottom floor: errors, YAML, files, checkpoints, console, cache, XLA options."""
