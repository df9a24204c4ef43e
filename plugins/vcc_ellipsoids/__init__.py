"""vcc_ellipsoids: ellipsoids summarising cliques (the ``mvee`` backend)."""

from .minvol import (
    KhachiyanResult,
    MinVolumeEllipsoid,
    MinVolumeEllipsoidParams,
    cvxpy_mvee,
    khachiyan_mvee,
    mvee,
)

__all__ = [
    "MinVolumeEllipsoid",
    "MinVolumeEllipsoidParams",
    "KhachiyanResult",
    "khachiyan_mvee",
    "cvxpy_mvee",
    "mvee",
]
