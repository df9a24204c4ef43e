"""Ellipsoid ``sphere``: a ball of fixed radius around each clique's centroid.

The uninformed start of IRIS used by the paper's baseline (IOS): the starting ellipsoid
carries no information about the free space, only a seed. The ball is
``{x : |x - c|^2 <= radius^2}``, ``c`` the mean of the clique's points (for a single
sample, the sample itself). If ``c`` collides (a centroid of a clique around an
obstacle), it moves to the clique point nearest to it (``recenter``, on by default), so
the inflator always gets a collision-free seed when the clique's points are free.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vcc_pipeline import Ellipsoid, StageError, param

__all__ = ["SphereEllipsoid", "SphereEllipsoidParams"]


@dataclass(frozen=True)
class SphereEllipsoidParams:
    radius: float = param(
        0.01, "radius of the ball around each clique's centroid (configuration units)", gt=0
    )
    recenter: bool = param(True, "if the centroid collides, move it to the clique point nearest to it")


class SphereEllipsoid:
    """One ball of ``radius`` per clique, centred on its centroid."""

    def __init__(self, params: SphereEllipsoidParams | None = None) -> None:
        self.params = params if params is not None else SphereEllipsoidParams()

    def fit(self, ctx, points: np.ndarray, cliques) -> list[Ellipsoid]:
        p = self.params
        pts = np.asarray(points, dtype=float)
        if not np.all(np.isfinite(pts)):
            raise StageError("ellipsoid", "sphere", "the sample points contain NaN or infinity")
        n = pts.shape[1]
        matrix = np.eye(n) / p.radius**2
        out = []
        for i, clique in enumerate(cliques):
            idx = np.asarray(clique, dtype=np.intp).ravel()
            if idx.size == 0:
                raise StageError("ellipsoid", "sphere", f"clique {i} is empty")
            out.append((pts[idx].mean(axis=0), idx))
        if p.recenter and out:
            free = np.asarray(ctx.checker.check_points(np.array([c for c, _ in out])), dtype=bool)
            for i in np.flatnonzero(~free):
                c, idx = out[i]
                d = np.linalg.norm(pts[idx] - c, axis=1)
                out[i] = (pts[idx[int(np.argmin(d))]].copy(), idx)
        return [Ellipsoid(center=c, matrix=matrix.copy(), clique=idx.copy()) for c, idx in out]
