"""The jobs on the top floor: optimize, simulate, robot check, the seed demo, plots."""
