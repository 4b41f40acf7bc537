"""Robot bodies: the shared robot model and the simulated (kinematic, PyBullet) and real bodies."""
