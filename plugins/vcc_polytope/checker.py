"""Exact collision queries among convex obstacles (boxes and H-polytopes).

Obstacles are CLOSED sets: a point on an obstacle's boundary is in collision, and a
segment that touches or grazes an obstacle (a face, an edge, a vertex) is in collision.

Tolerance. Every facet row has unit length, so the signed facet value
``s = a . x - b`` of a point is its signed distance to the facet's plane. A point is
taken to be on or inside a facet when ``s <= tol`` with

    tol = 1e-9 * max(1, max |domain bound|)

i.e. every obstacle is treated as grown by ``tol``. Rounding in ``a . x - b`` is about
1e-16 times the size of the coordinates, so ``tol`` is some seven orders of magnitude
above it (touching cases computed in floating point, such as a segment through a box's
corner, are reliably reported as collisions) and many orders below any feature size a
planner cares about. The error is one-sided: a segment that misses an obstacle by less
than ``tol`` is reported as colliding, never the other way round.

All facet values are computed by the same element-wise expression
(:func:`facet_values`), so the point query, the segment query and the fast visibility
graph agree bit for bit on every pair.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from vcc_pipeline.checker import CollisionChecker, adjacency_from_pairs

from .scene import Obstacle, PolytopeScene

__all__ = ["PolytopeChecker", "facet_values", "clip_segments", "TOLERANCE"]

#: Relative tolerance; the absolute one is ``TOLERANCE * scene.scale``.
TOLERANCE = 1e-9

_CHUNK = 1 << 20  # float entries per temporary (F x N) block
_LEAF = 8  # boxes per leaf of the visibility graph's bounding-box tree


def facet_values(A: np.ndarray, b: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``A @ points.T - b[:, None]`` (F, N), facet-major, summed in a fixed order (no
    BLAS), so a given point and facet always give the same bits whatever the shapes."""
    out = A[:, 0:1] * points[:, 0]
    for k in range(1, A.shape[1]):
        out += A[:, k : k + 1] * points[:, k]
    out -= b[:, None]
    return out


def clip_segments(s0: np.ndarray, s1: np.ndarray) -> np.ndarray:
    """Whether each segment meets the closed polytope {s <= 0}, given the facet values
    (m, P) of the segments' starts ``s0`` and ends ``s1`` (Cyrus-Beck clipping).

    Along a segment ``s(t) = s0 + t (s1 - s0)``; a facet with ``s0 > 0`` is entered at
    ``t = s0 / (s0 - s1)``, one with ``s1 > 0`` is left there, and the segment meets the
    polytope when the last entry is no later than the first exit (both in [0, 1]).
    A facet with both ends outside needs no special case: it gives an entry after 1 or
    an exit before 0 (or an infinite entry when ``s0 == s1 > 0``).
    """
    m, p = s0.shape
    enter = np.zeros(p)
    leave = np.ones(p)
    t = np.empty(p)
    with np.errstate(divide="ignore", invalid="ignore"):
        for f in range(m):
            x, y = s0[f], s1[f]
            np.subtract(x, y, out=t)
            np.divide(x, t, out=t)
            np.maximum(enter, t, out=enter, where=x > 0)
            np.minimum(leave, t, out=leave, where=y > 0)
    return enter <= leave


class PolytopeChecker(CollisionChecker):
    """Exact point, segment and visibility-graph queries for a :class:`PolytopeScene`.

    ``scene`` is the scene as loaded; ``padded_scene`` is what the queries use: every
    obstacle face pushed out by ``padding`` (row ``a x <= b`` becomes
    ``a x <= b + padding * ||a||``), clipped to the domain. ``tol`` is the absolute
    tolerance (see the module docstring).
    """

    def __init__(self, scene: PolytopeScene, padding: float = 0.0) -> None:
        super().__init__()
        padding = float(padding)
        if not (math.isfinite(padding) and padding >= 0):
            raise ValueError(f"padding must be a finite number >= 0, got {padding}")
        self.scene = scene
        self.padding = padding
        self.padded_scene = scene.padded(padding)
        self.lower = scene.lower.copy()
        self.upper = scene.upper.copy()
        self.tol = TOLERANCE * scene.scale
        ps = self.padded_scene
        self._A = ps.facet_A
        self._b = ps.facet_b + self.tol  # "s <= 0" below means "within tol"
        self._start = ps.facet_start
        self._is_box = ps.is_box
        # Boxes: faces are [I; -I], so the facet test is a bounds test on the tol-grown
        # box; the bounds below are the very numbers the facet values compare against.
        n = self.dimension
        self._box_lo = np.full((ps.num_obstacles, n), np.nan)
        self._box_hi = np.full((ps.num_obstacles, n), np.nan)
        for o in np.flatnonzero(self._is_box):
            i = self._start[o]
            self._box_hi[o] = self._b[i : i + n]
            self._box_lo[o] = -self._b[i + n : i + 2 * n]
        # Obstacles ordered by size (largest first): they block the most pairs.
        ext = np.prod(np.maximum(ps.bbox_upper - ps.bbox_lower, 1e-12 * ps.scale), axis=1)
        self._order = np.argsort(-ext, kind="stable")
        self._bvh, self._flat = self._build_bvh()

    def convex_obstacles(self, padded: bool = True) -> list[Obstacle]:
        """The obstacles clipped to the domain: as the queries see them (grown by
        ``padding``) or, with ``padded`` false, as the scene gives them."""
        return (self.padded_scene if padded else self.scene).obstacles

    @property
    def num_obstacles(self) -> int:
        return self.padded_scene.num_obstacles

    # -- points -------------------------------------------------------------------------
    def _points_free(self, points: np.ndarray) -> np.ndarray:
        free = np.ones(points.shape[0], dtype=bool)
        nf = self._A.shape[0]
        if nf == 0:
            return free
        rows = max(1, _CHUNK // nf)
        starts = self._start[:-1]
        for s in range(0, points.shape[0], rows):
            block = facet_values(self._A, self._b, points[s : s + rows])  # (F, N)
            worst = np.maximum.reduceat(block, starts, axis=0)  # (obstacles, N)
            free[s : s + rows] = ~(worst <= 0).any(axis=0)
        return free

    def obstacles_at(self, points: np.ndarray) -> list[np.ndarray]:
        """For each point (N, n), the indices of the (padded) obstacles containing it."""
        pts = self._as_points(points)
        if self._A.shape[0] == 0:
            return [np.zeros(0, dtype=int) for _ in range(pts.shape[0])]
        vals = facet_values(self._A, self._b, pts)
        worst = np.maximum.reduceat(vals, self._start[:-1], axis=0)
        return [np.flatnonzero(col <= 0) for col in worst.T]

    # -- segments -----------------------------------------------------------------------
    def _segments_free(self, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
        m = starts.shape[0]
        free = np.ones(m, dtype=bool)
        seg_lo = np.minimum(starts, ends)
        seg_hi = np.maximum(starts, ends)
        alive = np.arange(m)
        for o in self._order:
            if alive.size == 0:
                break
            if self._is_box[o]:
                # Both endpoints strictly outside one face <=> bounds do not overlap.
                near = np.all(
                    (seg_hi[alive] >= self._box_lo[o]) & (seg_lo[alive] <= self._box_hi[o]),
                    axis=1,
                )
                cand = alive[near]
            else:
                cand = alive
            if cand.size == 0:
                continue
            hit = self._hits(o, starts[cand], ends[cand])
            if hit.any():
                free[cand[hit]] = False
                alive = alive[free[alive]]
        return free

    def _hits(self, o: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        sl = slice(self._start[o], self._start[o + 1])
        A, bb = self._A[sl], self._b[sl]
        return clip_segments(facet_values(A, bb, a), facet_values(A, bb, b))

    # -- visibility graph ---------------------------------------------------------------
    def visibility_graph(self, points: np.ndarray) -> sp.csr_array:
        """Exact visibility graph of ``points`` (K, n): symmetric boolean CSR, empty
        diagonal; equal to the generic pairwise graph.

        Each point gets, per obstacle, an outcode (bit f set when it is strictly outside
        facet f); a pair whose outcodes share a bit lies outside that facet and cannot
        meet the obstacle; the remaining pairs are clipped exactly
        (:func:`clip_segments`) from the per-point facet values, crossing parameter
        ``s_i / (s_i - s_j)``. Boxes are visited through a bounding-box tree (a pair
        with both ends beyond one face of a node's box skips the whole subtree), other
        obstacles one by one; both loops are vectorised over the pairs still visible.
        """
        pts = self._as_points(points)
        k = pts.shape[0]
        self.segment_checks += k * (k - 1) // 2
        inside = self.within_limits(pts)
        idx = np.flatnonzero(inside)
        iu, ju = np.triu_indices(idx.size, 1)
        itype = np.int32 if k < 2**31 else np.int64
        I = idx[iu].astype(itype)
        J = idx[ju].astype(itype)
        if self.num_obstacles == 0 or I.size == 0:
            return adjacency_from_pairs(k, I, J)
        S = facet_values(self._A, self._b, pts)  # (F, K)
        codes, wide = self._outcodes(S > 0)
        alive = np.ones(I.size, dtype=bool)
        pos = np.arange(I.size, dtype=np.int64)
        if self._bvh is not None:
            self._visit(self._bvh, pts, S, codes, I, J, pos, alive)
        rest = pos[alive]
        I, J = I[rest], J[rest]
        for o in self._flat:
            if I.size == 0:
                break
            hit_pos = self._leaf_hits(o, S, codes, wide, I, J)
            if hit_pos is not None:
                keep = np.ones(I.size, dtype=bool)
                keep[hit_pos] = False
                I, J = I[keep], J[keep]
        return adjacency_from_pairs(k, I, J)

    def _leaf_hits(self, o, S, codes, wide, I, J):
        """Positions (into I, J) of the pairs whose segment meets obstacle ``o``."""
        sl = slice(self._start[o], self._start[o + 1])
        if o in wide:
            out = S[sl] > 0
            cand = np.flatnonzero(~(out[:, I] & out[:, J]).any(axis=0))
        else:
            c = codes[o]
            cand = np.flatnonzero((c[I] & c[J]) == 0)
        if cand.size == 0:
            return None
        So = S[sl]
        hit = clip_segments(So[:, I[cand]], So[:, J[cand]])
        return cand[hit] if hit.any() else None

    def _visit(self, node, pts, S, codes, I, J, pos, alive) -> None:
        lo, hi, members, children = node
        c = self._node_codes(pts, lo, hi)
        sel = np.flatnonzero(((c[I] & c[J]) == 0) & alive[pos])
        if sel.size == 0:
            return
        I, J, pos = I[sel], J[sel], pos[sel]
        if children:
            for child in children:
                self._visit(child, pts, S, codes, I, J, pos, alive)
            return
        for o in members:
            hit_pos = self._leaf_hits(o, S, codes, (), I, J)
            if hit_pos is not None:
                alive[pos[hit_pos]] = False
                keep = np.ones(I.size, dtype=bool)
                keep[hit_pos] = False
                I, J, pos = I[keep], J[keep], pos[keep]
                if I.size == 0:
                    return

    def _node_codes(self, pts: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Bits k (x_k < lo_k) and n + k (x_k > hi_k) of every point."""
        n = self.dimension
        code = np.zeros(pts.shape[0], dtype=self._node_dtype)
        for k in range(n):
            code |= (pts[:, k] < lo[k]).astype(self._node_dtype) << self._node_dtype(k)
            code |= (pts[:, k] > hi[k]).astype(self._node_dtype) << self._node_dtype(n + k)
        return code

    def _build_bvh(self):
        """A bounding-box tree over the boxes, as nested (lo, hi, members, children).

        A node's box is the hull of its members' tol-grown boxes, so a pair with both
        ends strictly beyond one of its faces is strictly beyond that face of every
        member: skipping the subtree drops only pairs the members' outcodes drop.
        Returns (tree or None, obstacles to visit one by one).
        """
        n = self.dimension
        boxes = np.flatnonzero(self._is_box)
        others = [int(o) for o in self._order if not self._is_box[o]]
        if 2 * n > 64 or boxes.size < 2 * _LEAF:
            order = [int(o) for o in self._order]
            return None, order
        self._node_dtype = (
            np.uint8 if 2 * n <= 8 else np.uint16 if 2 * n <= 16 else np.uint32 if 2 * n <= 32 else np.uint64
        )
        lo, hi = self._box_lo, self._box_hi
        centre = 0.5 * (lo + hi)
        size = np.prod(np.maximum(hi - lo, 1e-12 * self.scene.scale), axis=1)

        def build(members: np.ndarray):
            nlo = lo[members].min(axis=0)
            nhi = hi[members].max(axis=0)
            if members.size <= _LEAF:
                # Largest first within a leaf: they block the most pairs.
                ordered = members[np.argsort(-size[members], kind="stable")]
                return (nlo, nhi, [int(o) for o in ordered], ())
            spread = centre[members].max(axis=0) - centre[members].min(axis=0)
            axis = int(np.argmax(spread))
            ordered = members[np.argsort(centre[members, axis], kind="stable")]
            half = ordered.size // 2  # median split along the widest spread of centres
            kids = [build(ordered[:half]), build(ordered[half:])]
            return (nlo, nhi, None, tuple(kids))

        return build(boxes), others

    def _outcodes(self, outside: np.ndarray) -> tuple[np.ndarray, set[int]]:
        """Per-obstacle bit codes (obstacles, K) of ``outside`` (F, K): bit f of an
        obstacle's code is set where the point is strictly outside its f-th facet.
        Obstacles with more than 64 facets are listed in ``wide`` (handled without)."""
        counts = np.diff(self._start)
        wide = {int(o) for o in np.flatnonzero(counts > 64)}
        narrow = counts[counts <= 64]
        mmax = int(narrow.max()) if narrow.size else 1
        dtype = np.uint8 if mmax <= 8 else np.uint16 if mmax <= 16 else np.uint32 if mmax <= 32 else np.uint64
        local = np.arange(self._A.shape[0]) - np.repeat(self._start[:-1], counts)
        weights = np.where(
            local < 64,
            np.left_shift(np.uint64(1), np.minimum(local, 63).astype(np.uint64)),
            np.uint64(0),
        )
        bits = outside.astype(np.uint64) * weights[:, None]
        codes = np.bitwise_or.reduceat(bits, self._start[:-1], axis=0)
        return np.ascontiguousarray(codes.astype(dtype)), wide
