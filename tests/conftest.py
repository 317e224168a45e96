"""Test-run setup.

partwarp's caches (category models, convex pieces) live in one temporary folder per run, never
in the user's: every run starts from an empty cache, so its timings and results do not depend on
an earlier one, while tests of this run (in either xdist worker) that train the same model train
it once.

BLAS gets one thread per test process, as the benchmark's workers do: the tests' matrices are
small, and two xdist workers on two cores would otherwise share them with four BLAS threads
(measured: a fifth more CPU time for the same tests).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable
from typing import Any

import numpy  # noqa: F401  (loaded before the limit below, which covers loaded libraries only)
import pytest
import scipy.linalg  # noqa: F401  (its own BLAS, likewise)
from threadpoolctl import threadpool_limits

CACHE_ENV = "PARTWARP_CACHE"  # read by partwarp.cache.cache_root at every call
_WORKER_KEY = "partwarp_cache"
# the run's folder, the variable's value before the run, whether this process made the folder
_saved = pytest.StashKey[tuple[str, str | None, bool]]()
_blas = pytest.StashKey[threadpool_limits]()


def pytest_configure(config: pytest.Config) -> None:
    given = getattr(config, "workerinput", {}).get(_WORKER_KEY)
    folder = given or tempfile.mkdtemp(prefix="partwarp-test-cache-")
    config.stash[_saved] = (folder, os.environ.get(CACHE_ENV), given is None)
    os.environ[CACHE_ENV] = folder
    config.stash[_blas] = threadpool_limits(1, user_api="blas")


@pytest.hookimpl(optionalhook=True)
def pytest_configure_node(node: Any) -> None:
    """xdist controller: the workers share its cache folder."""
    node.workerinput[_WORKER_KEY] = node.config.stash[_saved][0]


def pytest_unconfigure(config: pytest.Config) -> None:
    config.stash[_blas].restore_original_limits()
    folder, before, owned = config.stash[_saved]
    if before is None:
        os.environ.pop(CACHE_ENV, None)
    else:
        os.environ[CACHE_ENV] = before
    if owned:
        shutil.rmtree(folder, ignore_errors=True)


@pytest.fixture(scope="session")
def trainer() -> Callable:
    """:func:`partwarp.category.train_category` through this run's model cache: the same
    objects, rng state and options give the model (and leave the rng in the state) that
    training gives, trained by whichever test asks first."""
    from partwarp.cache import ModelCache

    return ModelCache().train
