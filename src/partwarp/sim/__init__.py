"""PyBullet simulation: a world with a table, bodies from part objects, RGB-D cameras.

Every module here gets pybullet from :func:`load_pybullet`, which imports it without the line
("pybullet build time: ...") its C module writes to the process's stderr on import.
"""

from __future__ import annotations

import functools
import os
import sys
from types import ModuleType


@functools.cache
def load_pybullet() -> ModuleType:
    """The ``pybullet`` module, imported with file descriptor 2 sent to the null device (its
    C code writes to it directly, past ``sys.stderr``)."""
    sys.stderr.flush()
    saved, null = os.dup(2), os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 2)
        import pybullet
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(null)
    return pybullet
