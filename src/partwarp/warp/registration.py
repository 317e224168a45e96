"""Non-rigid Coherent Point Drift (CPD), a thin wrapper over ``pycpd``.

CPD (Myronenko & Song 2010) moves every source point by a smooth displacement field
``v(x) = sum_i G(x, y_i) w_i`` with a Gaussian kernel ``G(x, y) = exp(-|x - y|^2 / (2 beta^2))``.
The wrapper runs the registration in coordinates shared by source and target (both centred on
the source centroid and divided by one length, ``unit``), so ``alpha``, ``beta`` and
``tolerance`` mean the same for a 3 cm handle and a 30 cm rack, while the size difference
between source and target is kept (it is part of what the warp must learn).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from threadpoolctl import threadpool_limits

from partwarp.geometry import check_points


@dataclass(frozen=True)
class CPDWarp:
    """A fitted CPD displacement field, evaluable at any point.

    ``centers``: (m, 3) source points (metres) the kernel is centred on; ``weights``: (m, 3)
    kernel weights in normalised units; ``beta``: kernel width in normalised units;
    ``origin``: (3,) and ``unit``: the normalisation (x_norm = (x - origin) / unit).
    """

    centers: np.ndarray
    weights: np.ndarray
    beta: float
    origin: np.ndarray
    unit: float
    iterations: int

    def displacement(self, points: np.ndarray) -> np.ndarray:
        """Displacement (metres) of the field at ``points`` (n, 3) -> (n, 3)."""
        x = (np.asarray(points, dtype=np.float64) - self.origin) / self.unit
        c = (self.centers - self.origin) / self.unit
        sq = (x * x).sum(1)[:, None] + (c * c).sum(1)[None, :] - 2.0 * x @ c.T
        kernel = np.exp(-np.maximum(sq, 0.0) / (2.0 * self.beta**2))
        return kernel @ self.weights * self.unit


def register_nonrigid(
    source: np.ndarray,
    target: np.ndarray,
    *,
    alpha: float = 0.01,
    beta: float = 0.5,
    unit: float | None = None,
    max_iterations: int = 100,
    tolerance: float = 1e-6,
) -> CPDWarp:
    """Non-rigid CPD moving ``source`` (m, 3) onto ``target`` (n, 3), both in metres.

    ``unit`` (metres) is the length that ``beta`` is measured in; by default the source's
    RMS radius about its centroid. ``tolerance`` is on the change of the normalised variance.
    Cost and memory are O(m n) per iteration, so callers downsample first.
    """
    source = check_points(source, "CPD source", min_points=4)
    target = check_points(target, "CPD target", min_points=4)
    origin = source.mean(axis=0)
    if unit is None:
        unit = float(np.sqrt(((source - origin) ** 2).sum(1).mean()))
    if not unit > 0:
        raise ValueError("CPD source has zero extent")
    reg = _registration_class()(
        X=(target - origin) / unit, Y=(source - origin) / unit, alpha=alpha, beta=beta,
        max_iterations=max_iterations, tolerance=tolerance,
    )
    # Multi-threaded BLAS makes these (m, m) solves several times slower on 2 busy cores.
    with threadpool_limits(limits=1, user_api="blas"):
        reg.register()
    return CPDWarp(source.copy(), np.array(reg.W), float(beta), origin, float(unit),
                   int(reg.iteration))


def _registration_class() -> type:
    """pycpd's deformable CPD with cheaper E- and M-steps (imported lazily, keeping imports
    fast), giving the same numbers.

    pycpd builds an (m, n, 3) array of differences for the squared distances and tiles the
    normaliser to (m, n); summing one coordinate at a time in place is about 8 times faster.
    It builds ``diag(P1) @ G`` as a dense (m, m) by (m, m) product; scaling G's rows gives the
    same matrix in O(m^2).
    """
    from pycpd import DeformableRegistration

    class _FastDeformable(DeformableRegistration):
        def expectation(self) -> None:
            P, term = np.zeros((self.M, self.N)), np.empty((self.M, self.N))
            for d in range(self.D):
                np.subtract(self.X[None, :, d], self.TY[:, d, None], out=term)
                P += term * term
            np.exp(-P / (2 * self.sigma2), out=P)
            c = (2 * np.pi * self.sigma2) ** (self.D / 2) * self.w / (1 - self.w) * self.M / self.N
            den = P.sum(axis=0)
            den[den == 0] = np.finfo(float).eps
            P /= den + c
            self.P, self.Pt1, self.P1 = P, P.sum(axis=0), P.sum(axis=1)
            self.Np = np.sum(self.P1)

        def update_transform(self) -> None:
            A = self.P1[:, None] * self.G + self.alpha * self.sigma2 * np.eye(self.M)
            B = self.P @ self.X - self.P1[:, None] * self.Y
            self.W = np.linalg.solve(A, B)

    return _FastDeformable
