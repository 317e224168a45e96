"""Where partwarp keeps what it can compute again: convex pieces, demo category models."""

from __future__ import annotations

import os
from pathlib import Path


def cache_root() -> Path:
    """``$PARTWARP_CACHE`` if set, else ``$XDG_CACHE_HOME/partwarp``, else ``~/.cache/partwarp``."""
    root = os.environ.get("PARTWARP_CACHE")
    if root:
        return Path(root)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "partwarp"
