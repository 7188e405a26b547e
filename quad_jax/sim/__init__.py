"""Simulation: the controller, MJX and native rollouts, randomisation, energy, rendering."""
