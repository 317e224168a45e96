"""PyBullet simulation: bodies from part objects (more in the benchmark issue)."""
