"""PyBullet simulation: a world with a table, bodies from part objects, RGB-D cameras."""
