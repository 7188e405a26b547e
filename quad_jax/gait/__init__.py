"""Gaits: kinematics, phase, swing curves, the planner and the named gaits (pure JAX)."""
