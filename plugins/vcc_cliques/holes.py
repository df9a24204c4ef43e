"""Hole-aware cliques (paper, Section VI).

A clique of the visibility graph need not be a convex set of C-free: its convex hull can
enclose a hole. The evidence available from the samples is a *witness*: a sample ``v``
that is not a member, lies in the convex hull of the clique's points, and does not see
some member ``u`` (no edge ``v-u`` in the visibility graph). Both ``v`` and ``u`` lie in
the hull, so the hull contains the segment ``v-u``, which is in collision: the hull is
not collision-free. (A non-member inside the hull that sees every member is no
evidence of a hole and is not a witness.) The paper's condition "every vertex inside the
hull is a member" forbids exactly these for a maximal clique.

:func:`hull_witnesses` finds every witness of a clique exactly: a convex-hull facet test
(Qhull) narrows the samples down, and a linear program (``scipy.optimize.linprog``,
HiGHS dual simplex) confirms each one and returns a *support*: at most ``n + 1`` members
whose hull already contains ``v`` (a basic solution of ``sum l_j q_j = v, sum l_j = 1,
l >= 0``; Caratheodory). The support gives the cut the ``cpsat`` backend adds (no clique
may contain the support without ``v``, or the support plus a member ``v`` does not see);
:func:`repair_clique` (the ``greedy`` backend) removes members until no witness is left.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, QhullError

__all__ = ["Witness", "hull_witnesses", "in_hull_support", "repair_clique"]


@dataclass(frozen=True)
class Witness:
    """Sample ``vertex`` lies in conv(points[``support``]) (``support`` is a subset of
    the clique of at most n + 1 members) and does not see ``unseen`` (clique members)."""

    vertex: int
    support: np.ndarray
    unseen: np.ndarray


def in_hull_support(pts: np.ndarray, x: np.ndarray, tol: float = 1e-9) -> np.ndarray | None:
    """Indices (into ``pts``) of at most n + 1 points whose convex hull contains ``x``,
    or ``None`` when ``x`` is not in conv(pts) (an exact LP feasibility check)."""
    m, n = pts.shape
    a_eq = np.vstack([pts.T, np.ones((1, m))])
    b_eq = np.append(x, 1.0)
    res = linprog(
        np.zeros(m),
        A_eq=a_eq,
        b_eq=b_eq,
        bounds=(0, None),
        method="highs-ds",
        options={"primal_feasibility_tolerance": max(tol, 1e-10)},
    )
    if res.status != 0:
        return None
    lam = res.x
    support = np.flatnonzero(lam > 1e-12)
    if support.size > n + 1:  # not a vertex solution: keep the n + 1 largest weights
        support = np.sort(support[np.argsort(-lam[support], kind="stable")[: n + 1]])
    return support


def _inside_mask(pts: np.ndarray, query: np.ndarray, tol: float) -> np.ndarray | None:
    """Which rows of ``query`` lie in conv(pts) (within ``tol``), by the hull's facet
    inequalities; ``None`` when the hull is degenerate (flat) and Qhull cannot help."""
    m, n = pts.shape
    if m < n + 1 or n < 2:
        return None
    try:
        hull = ConvexHull(pts)
    except (QhullError, ValueError):
        return None
    eq = hull.equations
    return np.all(query @ eq[:, :-1].T + eq[:, -1] <= tol, axis=1)


def hull_witnesses(
    points: np.ndarray,
    adj: np.ndarray,
    clique: np.ndarray,
    tol: float = 1e-9,
    limit: int | None = None,
    supports: bool = True,
) -> list[Witness]:
    """Every witness of a hole in conv(points[clique]) among all samples (see the
    module note), at most ``limit`` of them (all when ``None``), in vertex order.
    ``supports = False`` skips the LPs where the facet test decided (the witnesses
    then have an empty ``support``)."""
    clique = np.asarray(clique, dtype=np.intp)
    k = points.shape[0]
    if clique.size < 2:
        return []
    pts = points[clique]
    member = np.zeros(k, dtype=bool)
    member[clique] = True
    # A witness does not see some member, and lies in the clique's bounding box.
    blind = ~member & ~np.all(adj[:, clique], axis=1)
    lo, hi = pts.min(axis=0) - tol, pts.max(axis=0) + tol
    blind &= np.all((points >= lo) & (points <= hi), axis=1)
    cand = np.flatnonzero(blind)
    if cand.size == 0:
        return []
    inside = _inside_mask(pts, points[cand], tol)
    if inside is not None:
        cand = cand[inside]
    out = []
    for v in cand:
        if supports or inside is None:
            support = in_hull_support(pts, points[v], tol)
            if support is None:
                continue
            support = clique[support]
        else:
            support = np.zeros(0, dtype=np.intp)
        unseen = clique[~adj[v, clique]]
        out.append(Witness(int(v), support, unseen))
        if limit is not None and len(out) >= limit:
            break
    return out


def repair_clique(points: np.ndarray, adj: np.ndarray, clique: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Remove members of ``clique`` until its hull holds no witness of a hole.

    Each round removes the member that most witnesses do not see (ties: the one in
    most witnesses' supports where those were computed, then the lowest index):
    removing it removes the evidence, and often shrinks the hull away from the
    witnesses. One facet test (Qhull) per round, LPs only for flat hulls. Returns the
    sorted remaining members (possibly fewer than two).
    """
    clique = np.sort(np.asarray(clique, dtype=np.intp))
    while clique.size >= 2:
        found = hull_witnesses(points, adj, clique, tol, supports=False)
        if not found:
            break
        score = np.zeros(clique.size, dtype=np.intp)
        for w in found:
            score[np.searchsorted(clique, w.support)] += 1
            score[np.searchsorted(clique, w.unseen)] += clique.size + 1
        clique = np.delete(clique, int(score.argmax()))
    return clique
