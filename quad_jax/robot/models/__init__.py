"""Built-in robot models shipped with quad_jax (package data).

Each robot is a pair: ``<name>.xml`` (MJCF, mesh-free, feet-only contacts, torque motors)
and ``<name>.yaml`` (the robot spec read by :func:`quad_jax.robot.loader.load_robot`).
"""
