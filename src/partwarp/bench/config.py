"""What a benchmark run is (:class:`BenchConfig`) and what one row of one trial gave
(:class:`TrialResult`), the two records a results file holds."""

from __future__ import annotations

import zlib
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

from partwarp.conventions import SEGMENTATIONS, Mode, check_mode
from partwarp.objects import get_family
from partwarp.sim.cameras import DEFAULT_RESOLUTION
from partwarp.skill import METHODS
from partwarp.tasks import get_task

ORACLE = "oracle"
UNAVAILABLE = "unavailable"  # the failure of a row that cannot run on its trial's objects


@dataclass(frozen=True)
class BenchConfig:
    """What a benchmark run is; every field goes into the results file's first line.

    ``demos``: independent demonstrations, each with its own training objects, scene and
    skills (:mod:`partwarp.bench.lessons`); trial ``i`` uses demonstration ``i % demos``.
    ``test_dist`` / ``train_dist``: the built-in distributions test and training objects come
    from (ignored for a category whose objects are given; ``objects`` then names their source);
    ``resolution``: camera image (width, height); ``depth_noise_m`` / ``drop``: see
    :func:`partwarp.sim.cameras.observe`; ``viewpoints``: the methods get the cameras'
    positions with the clouds (the fits' free-space term, :mod:`partwarp.observation`), as a
    robot knows its cameras' extrinsics; ``segmentation``: where the clouds' part labels come
    from (:data:`SEGMENTATIONS`, :mod:`partwarp.bench.observe`).
    """

    task: str
    methods: tuple[str, ...] = ("psw", "iw")
    trials: int = 300
    seed: int = 0
    test_dist: str = "wide"
    train_dist: str = "train"
    pose_mode: Mode = "upright"
    n_train: int = 5
    resolution: tuple[int, int] = DEFAULT_RESOLUTION
    depth_noise_m: float = 0.0
    drop: float = 0.0
    viewpoints: bool = True
    oracle: bool = True
    objects: Mapping[str, str] = field(default_factory=dict)
    demos: int = 1
    segmentation: str = "truth"

    def __post_init__(self) -> None:
        get_task(self.task)
        unknown = [m for m in self.methods if m not in METHODS]
        if unknown or not self.methods:
            raise ValueError(f"unknown method(s) {unknown or '(none given)'}; choose from "
                             f"{sorted(METHODS)}")
        if self.trials < 1 or self.n_train < 2:
            raise ValueError(f"need trials >= 1 and n_train >= 2, got {self.trials}, "
                             f"{self.n_train}")
        if not 1 <= self.demos <= self.trials:
            raise ValueError(f"the number of demonstrations must be between 1 and the number "
                             f"of trials ({self.trials}), got {self.demos}")
        check_mode(self.pose_mode)
        task = get_task(self.task)
        if self.segmentation not in SEGMENTATIONS:
            raise ValueError(f"segmentation must be one of {SEGMENTATIONS}, got "
                             f"{self.segmentation!r}")
        for dist in (self.test_dist, self.train_dist):  # before any training, not after it
            for category in {task.child, task.teacher, task.parent}:
                get_family(category).check_dist(dist)
        if len(self.resolution) != 2 or min(self.resolution) < 1:
            raise ValueError(f"camera resolution must be two positive pixel counts, got "
                             f"{self.resolution}")
        if not (self.depth_noise_m >= 0 and 0 <= self.drop < 1):
            raise ValueError(f"need depth noise >= 0 m and a dropped fraction in [0, 1), got "
                             f"{self.depth_noise_m} and {self.drop}")

    @property
    def rows(self) -> tuple[str, ...]:
        """The methods' names, then the oracle's if it is run."""
        return (*self.methods, ORACLE) if self.oracle else self.methods

    def demo_of(self, trial: int) -> int:
        """The demonstration whose skills trial ``trial`` uses (trials split evenly, in turn)."""
        return trial % self.demos

    def to_dict(self) -> dict[str, Any]:
        record = asdict(self)
        record.update(methods=list(self.methods), resolution=list(self.resolution),
                      objects=dict(self.objects))
        return record


@dataclass(frozen=True, kw_only=True)
class TrialResult:
    """One method on one trial. ``failure``: the success check's (None on success), or
    ``"error"`` with the exception in ``error``, or ``"unavailable"`` (the oracle on objects
    without task frames; ``error`` says what they lack); ``timings`` in seconds
    (``transfer_s`` is the method's whole transfer); ``child`` / ``parent``: the test objects'
    parameters (an imported object's: its source file or folder); ``demo``:
    the demonstration whose skill placed it; ``offset_m``: how far the placement is from the
    task's ideal (:attr:`partwarp.tasks.Task.offset`; None without task frames); ``poured`` /
    ``spilled``: a pour's shares of the liquid that left the vessel and of it that missed the
    mug (:mod:`partwarp.bench.pour`; None for other checks); ``labels``: with perception, the
    share of each part's points ("child/cup") that got its label, and ``reprompt``: whether a
    part came out missing or overlapping another (None with the truth's labels)."""

    trial: int
    method: str
    success: bool
    failure: str | None
    error: str | None
    timings: Mapping[str, float]
    child: Mapping[str, Any]
    parent: Mapping[str, Any]
    penetration_m: float | None = None
    normal_force_n: float | None = None
    confidence: float | None = None
    paper_failure: str | None = None
    settled_m: float | None = None
    demo: int = 0
    offset_m: float | None = None
    poured: float | None = None
    spilled: float | None = None
    labels: Mapping[str, float] | None = None
    reprompt: bool | None = None

    @property
    def paper_success(self) -> bool:
        """Success with clipping judged by the contact force alone, as the paper does
        (:mod:`partwarp.bench.success`)."""
        return self.error is None and self.paper_failure is None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def stream_key(name: str) -> int:
    """A stable integer per name, to seed a named random stream (Python's hash() changes
    between processes)."""
    return zlib.crc32(name.encode())
