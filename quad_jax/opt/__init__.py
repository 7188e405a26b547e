"""Optimisation: search space, objectives, gradient estimators, the optimiser, baselines."""
