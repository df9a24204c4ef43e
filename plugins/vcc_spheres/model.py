"""Sphere sets whose union contains a link's collision geometry.

Construction (exact containment, no sampling bound needed): a solid S that is a convex
polytope {x : A x <= b} (a box, a mesh's convex hull, a cylinder replaced by the prism
of a regular polygon circumscribed about its circle, so the prism contains it) is cut
into the cells of a grid, each cell S ∩ box a polytope whose vertices qhull computes
(from an interior point: the cells' Chebyshev centres, one LP for all of them). A greedy
set cover picks balls B(c, depth(c) + target) centred at the cells' centroids and at
those points pushed onto the medial surface (depth: the distance to the nearest face);
a ball covers a cell when it holds all the cell's vertices, so it contains the cell (a
ball is convex). A cell no candidate holds is split in 8 (twice at most); one still left
gets the ball around its own vertices. Every radius gets ``_SLACK`` (1e-7 m) for the
vertices' rounding. Spheres are themselves; a capsule of radius r and length l is
covered by m spheres on its axis at spacing d = l/(m-1) of radius sqrt(r^2 + (d/2)^2)
(each covers the piece of the cylinder within d/2 of it, the end ones the caps).

Protrusion of a set (how far it sticks out of S) is measured along the solid's face
normals: max over spheres and faces of ``n . c + r - b`` (for cylinders and capsules
with the true round surface). ``protrusion`` asks for the cover at that protrusion
(an error when it needs more than ``max_spheres``); ``spheres_per_link`` fixes the count
instead (split over the link's geometries by volume) and takes the smallest protrusion
of a fixed ladder whose cover fits in it.

Sets are cached on disk (``$VCC_CACHE_DIR/spheres`` or ``~/.cache/vcc_pipeline/spheres``,
or ``cache_dir``), keyed by a hash of the geometry's content and the request.
"""

from __future__ import annotations

import hashlib
import logging
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vcc_pipeline import PROGRESS_LOGGER, ConfigError

__all__ = [
    "LinkSpheres",
    "enclose",
    "protrusion",
    "build_link_spheres",
    "write_sphere_urdf",
    "sphere_cache_dir",
]

_VERSION = "5"  # 5: the cells' interior points from one LP (radii move by < 1e-12 m)
_progress = logging.getLogger(PROGRESS_LOGGER)
_SLACK = 1e-7
_PRISM_SIDES = 24


@dataclass
class LinkSpheres:
    """Spheres of every moving link, in the link's frame: ``link`` (S,), ``centre`` (S, 3),
    ``radius`` (S,), sorted by link; ``protrusion`` per geometry (metres); ``geometry``
    (S,): the index in ``model.geometries`` of the geometry each sphere covers."""

    link: np.ndarray
    centre: np.ndarray
    radius: np.ndarray
    protrusion: dict[int, float]
    geometry: np.ndarray | None = None


def sphere_cache_dir(cache_dir: Path | None = None) -> Path:
    if cache_dir is not None:
        return Path(cache_dir)
    root = os.environ.get("VCC_CACHE_DIR")
    return (Path(root) if root else Path.home() / ".cache" / "vcc_pipeline") / "spheres"


# -- halfspaces -----------------------------------------------------------------------
def halfspaces(geom) -> tuple[np.ndarray, np.ndarray] | None:
    """(A, b) with unit rows, ``A x <= b`` a polytope containing the shape (geometry
    frame); None for spheres and capsules."""
    if geom.kind == "box":
        h = 0.5 * np.asarray(geom.size, dtype=float)
        A = np.vstack([np.eye(3), -np.eye(3)])
        return A, np.concatenate([h, h])
    if geom.kind == "cylinder":
        r, length = geom.size
        ang = 2 * np.pi * np.arange(_PRISM_SIDES) / _PRISM_SIDES
        A = np.column_stack([np.cos(ang), np.sin(ang), np.zeros_like(ang)])
        A = np.vstack([A, [0, 0, 1], [0, 0, -1]])
        return A, np.concatenate([np.full(_PRISM_SIDES, r), [0.5 * length, 0.5 * length]])
    if geom.kind == "convex":
        return hull_halfspaces(geom.vertices)
    return None


def hull_halfspaces(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit-normal facets ``A x <= b`` of the convex hull of ``vertices``, duplicates merged."""
    from scipy.spatial import ConvexHull

    eq = ConvexHull(np.asarray(vertices, dtype=float)).equations
    eq = eq / np.linalg.norm(eq[:, :3], axis=1, keepdims=True)
    eq = np.unique(np.round(eq, 12), axis=0)
    return eq[:, :3], -eq[:, 3]


# -- fitting --------------------------------------------------------------------------
def _chebyshev(A, b) -> tuple[np.ndarray, float]:
    from scipy.optimize import linprog

    c = np.zeros(4)
    c[3] = -1
    A_ub = np.column_stack([A, np.linalg.norm(A, axis=1)])
    res = linprog(c, A_ub=A_ub, b_ub=b, bounds=[(None, None)] * 3 + [(0, None)])
    if res.status != 0:
        return np.zeros(3), 0.0
    return res.x[:3], float(res.x[3])


def _chebyshev_many(systems) -> tuple[np.ndarray, np.ndarray]:
    """Chebyshev centres and radii of the polytopes ``systems`` [(A, b), ...], as one
    block-diagonal LP (the blocks share no variable, so each block's part of the optimum
    is its own centre; one solve avoids the per-call overhead of thousands of small LPs).
    A radius below zero means the polytope is empty; ``t`` is free so every block is feasible."""
    from scipy.optimize import linprog
    from scipy.sparse import block_diag

    blocks = [np.column_stack([A, np.linalg.norm(A, axis=1)]) for A, _ in systems]
    c = np.tile([0.0, 0.0, 0.0, -1.0], len(systems))
    res = linprog(
        c,
        A_ub=block_diag(blocks, format="csr"),
        b_ub=np.concatenate([b for _, b in systems]),
        bounds=(None, None),
    )
    if res.status != 0:
        out = [_chebyshev(A, b) for A, b in systems]
        return np.array([x for x, _ in out]), np.array([t for _, t in out])
    x = res.x.reshape(-1, 4)
    return x[:, :3], x[:, 3]


def _ball(points: np.ndarray) -> tuple[np.ndarray, float]:
    """A small ball containing ``points`` (Badoiu-Clarkson iterations; the radius is the
    exact largest distance from the final centre, so containment is exact)."""
    c = points.mean(axis=0)
    for i in range(1, 200):
        far = points[np.argmax(np.sum((points - c) ** 2, axis=1))]
        c = c + (far - c) / (i + 1)
    return c, float(np.sqrt(np.max(np.sum((points - c) ** 2, axis=1))))


def _box_halfspaces(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    return np.vstack([np.eye(3), -np.eye(3)]), np.concatenate([hi, -lo])


def _grid(lo, hi, size) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper corners of a grid of boxes of side at most ``size`` over [lo, hi]."""
    n = np.maximum(1, np.ceil((hi - lo) / size - 1e-9)).astype(int)
    step = (hi - lo) / n
    idx = np.stack(np.meshgrid(*[np.arange(k) for k in n], indexing="ij"), -1).reshape(-1, 3)
    return lo + idx * step, lo + (idx + 1) * step


def _cells(A, b, los, his) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(vertices, box lo, box hi) of every non-flat cell S ∩ box of the boxes [los, his];
    the cells together are the whole of S within the boxes. The boxes that faces of S cut
    get their interior points from one LP (``_chebyshev_many``)."""
    from scipy.spatial import HalfspaceIntersection

    corner = np.stack(np.meshgrid([0, 1], [0, 1], [0, 1], indexing="ij"), -1).reshape(-1, 3)
    pts_all = los[:, None, :] + corner[None] * (his - los)[:, None, :]  # (N, 8, 3)
    out_all = np.einsum("nkj,fj->nkf", pts_all, A) > b  # corner k outside face f
    live = np.flatnonzero(~np.any(np.all(out_all, axis=1), axis=1))  # no face has the box outside
    cut = np.any(out_all[live], axis=1)  # the faces that cut each box (the rest hold on it)
    systems = []
    for c, f in zip(live, cut):
        if f.any():
            Bb, bb = _box_halfspaces(los[c], his[c])
            systems.append((np.vstack([A[f], Bb]), np.concatenate([b[f], bb])))
    centres = iter(zip(systems, *_chebyshev_many(systems))) if systems else iter(())
    cells = []
    for c, f in zip(live, cut):
        if not f.any():
            cells.append((pts_all[c], los[c], his[c]))
            continue
        (Ac, bc), x, t = next(centres)
        if t >= 1e-9:  # an empty or flat cell is skipped: its neighbours cover it
            cells.append((HalfspaceIntersection(np.column_stack([Ac, -bc]), x).intersections, los[c], his[c]))
    return cells


def _covers(cand, rad, cells) -> np.ndarray:
    """cover[j, i]: every vertex of cell i lies in ball j."""
    from scipy.spatial import cKDTree
    from scipy.spatial.distance import cdist

    vmax = max(len(c[0]) for c in cells)
    V = np.empty((len(cells), vmax, 3))
    for i, (v, _, _) in enumerate(cells):
        V[i, : len(v)] = v
        V[i, len(v) :] = v[0]
    # A ball holding every vertex of a cell holds their mean (balls are convex), so
    # only the cells whose mean lies within the radius (and a rounding margin) are tested.
    near = cKDTree(V.mean(axis=1)).query_ball_point(cand, rad * (1 + 1e-9) + 1e-12)
    cover = np.zeros((len(cand), len(cells)), dtype=bool)
    for j, idx in enumerate(near):
        if idx:
            d = cdist(cand[j : j + 1], V[idx].reshape(-1, 3), "sqeuclidean").reshape(len(idx), vmax)
            cover[j, idx] = np.all(d <= rad[j] ** 2, axis=1)
    return cover


def _greedy(cover, chosen: list[int], limit: int) -> tuple[list[int], np.ndarray]:
    left = ~np.any(cover[chosen], axis=0) if chosen else np.ones(cover.shape[1], dtype=bool)
    chosen = list(chosen)
    while left.any() and len(chosen) <= limit:
        gain = cover[:, left].sum(axis=1)
        j = int(np.argmax(gain))
        if gain[j] == 0:
            break
        chosen.append(j)
        left &= ~cover[j]
    return chosen, np.flatnonzero(left)


def _cover_polytope(A, b, target: float, size: float, limit: int = 1 << 30):
    """Greedy set cover of the cells by candidate balls B(c, depth(c) + target) centred
    at the cells' centroids (each protrudes at most ``target`` past any face). A cell no
    candidate contains is split in 8 (twice at most, adding the parts' centroids as
    candidates); one still left gets the ball around its own vertices. None when the
    cover needs more than ``limit`` balls."""
    verts = _vertices(A, b)
    cells = _cells(A, b, *_grid(verts.min(axis=0), verts.max(axis=0), size))
    cand = np.empty((0, 3))
    chosen: list[int] = []
    for level in range(3):
        new = np.array([v.mean(axis=0) for v, _, _ in cells])
        cand = np.vstack([cand, new, _medial(A, b, new)])
        rad = np.maximum(np.min(b[None, :] - cand @ A.T, axis=1), 0) + target
        chosen, left = _greedy(_covers(cand, rad, cells), chosen, limit)
        if len(chosen) + (left.size if level == 2 else 0) > limit:
            return None
        if left.size == 0 or level == 2:
            break
        split = [
            _grid(cells[i][1], cells[i][2], 0.5 * float(np.max(cells[i][2] - cells[i][1]))) for i in left
        ]
        cells = _cells(A, b, np.vstack([lo for lo, _ in split]), np.vstack([hi for _, hi in split]))
        # the chosen balls stay chosen; the sub-cells are what is left to cover
    centres = [cand[j] for j in chosen]
    radii = [rad[j] + _SLACK for j in chosen]
    for i in left:
        c, r = _ball(cells[i][0])
        centres.append(c)
        radii.append(r + _SLACK)
    return np.array(centres), np.array(radii)


def _medial(A, b, x: np.ndarray) -> np.ndarray:
    """Each point moved away from its nearest face until another face is as near: onto
    the medial surface, where the deepest (largest) candidate balls are."""
    d = b[None, :] - x @ A.T  # (N, F) distances to the faces' planes
    near = np.argmin(d, axis=1)
    a = A[near]  # (N, 3) outward normal of the nearest face
    cos = a @ A.T  # (N, F)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (d - d[np.arange(len(x)), near][:, None]) / (1.0 - cos)
    s[(cos >= 1.0 - 1e-12) | ~np.isfinite(s) | (s < 0)] = np.inf
    s = np.min(s, axis=1)
    s[~np.isfinite(s)] = 0.0
    return x - s[:, None] * a


def _vertices(A, b) -> np.ndarray:
    from scipy.spatial import HalfspaceIntersection

    return HalfspaceIntersection(np.column_stack([A, -b]), _chebyshev(A, b)[0]).intersections


def _fit_polytope(A, b, k, target):
    """With ``target``: the cover for that protrusion (None if it takes more than ``k``
    balls). Without: the smallest protrusion (from a ladder) whose cover has at most
    ``k`` balls, or the coarsest cover of the ladder."""
    verts = _vertices(A, b)
    ext = verts.max(axis=0) - verts.min(axis=0)
    size = float(min(0.02, max(ext.min() / 4, ext.max() / 24)))
    if target is not None:
        return _cover_polytope(A, b, target, size, k)
    ladder = (0.001, 0.002, 0.003, 0.005, 0.0075, 0.01, 0.015, 0.02, 0.03, 0.05, 0.08, 0.12)
    lo, hi, found = 0, len(ladder) - 1, None  # bisection: the count falls as p grows
    while lo <= hi:
        mid = (lo + hi) // 2
        out = _cover_polytope(A, b, ladder[mid], max(size, ladder[mid]), k)
        if out is not None:
            found, hi = out, mid - 1
        else:
            lo = mid + 1
    if found is not None:
        return found
    c, r = _ball(verts)  # one ball around every vertex
    return c[None], np.array([r + _SLACK])


def enclose(geom, k: int, target: float | None = None):
    """About ``k`` spheres (centres (m, 3) in the geometry frame, radii (m,)) whose
    union contains the shape; with ``target``, a set that protrudes at most that much,
    or None when that takes more than ``k`` spheres."""
    if geom.kind == "sphere":
        return np.zeros((1, 3)), np.array([float(geom.size[0]) + _SLACK])
    if geom.kind == "capsule":
        r, length = (float(v) for v in geom.size)
        m = max(2, int(k))
        if target is not None:  # sqrt(r^2 + d^2/4) - r <= target
            d_max = 2 * np.sqrt(max((r + target) ** 2 - r * r, 1e-18))
            m = min(m, max(2, int(np.ceil(length / d_max)) + 1))
        z = np.linspace(-0.5 * length, 0.5 * length, m)
        d = length / (m - 1)
        c = np.column_stack([np.zeros(m), np.zeros(m), z])
        return c, np.full(m, np.sqrt(r * r + 0.25 * d * d) + _SLACK)
    A, b = halfspaces(geom)
    if target is not None and geom.kind == "cylinder":  # the prism sticks out of the cylinder
        target = max(target - geom.size[0] * (1 / np.cos(np.pi / _PRISM_SIDES) - 1), 1e-4)
    return _fit_polytope(A, b, int(k), target)


def protrusion(geom, centres: np.ndarray, radii: np.ndarray) -> float:
    """How far the spheres reach past the shape's faces (metres, >= 0 up to rounding)."""
    if geom.kind == "sphere":
        return float(np.max(np.linalg.norm(centres, axis=1) + radii) - geom.size[0])
    if geom.kind in ("cylinder", "capsule"):
        r, length = geom.size
        radial = np.linalg.norm(centres[:, :2], axis=1) + radii - r
        axial = np.abs(centres[:, 2]) + radii - 0.5 * length - (r if geom.kind == "capsule" else 0)
        return float(max(radial.max(), axial.max()))
    A, b = halfspaces(geom)
    return float(np.max(centres @ A.T + radii[:, None] - b[None, :]))


def _volume(geom) -> float:
    from scipy.spatial import ConvexHull

    if geom.kind == "box":
        return float(np.prod(geom.size))
    if geom.kind == "cylinder":
        return float(np.pi * geom.size[0] ** 2 * geom.size[1])
    if geom.kind == "sphere":
        return float(4 / 3 * np.pi * geom.size[0] ** 3)
    if geom.kind == "capsule":
        r, length = geom.size
        return float(np.pi * r * r * (length + 4 / 3 * r))
    return float(ConvexHull(geom.vertices).volume)


# -- per link, cached -----------------------------------------------------------------
_KINDS = ("box", "cylinder", "sphere", "capsule", "convex")


def _content_key(geom, k: int, target) -> str:
    sig = f"{_VERSION}|{geom.kind}|{tuple(float(s) for s in geom.size)}|{k}|{target}"
    h = hashlib.sha256(sig.encode())
    if geom.vertices is not None:
        h.update(np.ascontiguousarray(np.round(geom.vertices, 12)).tobytes())
    return h.hexdigest()[:32]


def _cached_enclose(geom, k: int, target, cache: Path | None, name: str = "?"):
    if cache is None:
        return enclose(geom, k, target)
    path = cache / f"{_content_key(geom, k, target)}.npz"
    if path.is_file():
        try:
            with np.load(path) as data:
                return data["centre"], data["radius"]
        except (OSError, ValueError, KeyError):
            pass  # a damaged entry: recompute it
    what = geom.kind if geom.vertices is None else f"mesh hull of {len(geom.vertices)} vertices"
    _progress.info("spheres: fitting link %r (%s); first use, cached in %s", name, what, cache)
    out = enclose(geom, k, target)
    if out is None:
        return None
    c, r = out
    cache.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp.npz")
    np.savez(tmp, centre=c, radius=r)
    os.replace(tmp, path)
    return c, r


def _fit_to_protrusion(geom, target: float, max_spheres: int, cache, name: str):
    out = _cached_enclose(geom, max_spheres, target, cache, name)
    c, r = out if out is not None else (np.zeros((0, 3)), np.zeros(0))
    p = protrusion(geom, c, r) if out is not None else np.inf
    if out is None or len(r) > max_spheres or p > target + 1e-6:
        raise ConfigError(
            f"link {name!r} ({geom.kind}): the sphere budget (visibility.max_spheres = "
            f"{max_spheres}) cannot reach this protrusion; "
            "raise visibility.max_spheres or visibility.protrusion",
            key="visibility.protrusion",
            value=target,
        )
    return c, r, p


def build_link_spheres(
    model,
    moving: np.ndarray,
    *,
    protrusion_target: float = 0.004,
    spheres_per_link: int | None = None,
    max_spheres: int = 1024,
    cache_dir: Path | None = None,
    use_cache: bool = True,
) -> LinkSpheres:
    """Spheres (link frame) for every geometry of the links with ``moving[link]`` True."""
    cache = sphere_cache_dir(cache_dir) if use_cache else None
    by_link: dict[int, list] = {}
    for gidx, g in enumerate(model.geometries):
        if moving[g.link]:
            if g.kind not in _KINDS:
                raise ConfigError(
                    f"link {model.link_names[g.link]!r} has a {g.kind!r} collision "
                    "geometry the sphere model cannot enclose",
                    key="visibility.backend",
                    value="spheres",
                    allowed=_KINDS,
                )
            by_link.setdefault(g.link, []).append((gidx, g))
    links, centres, radii, geo, prot = [], [], [], [], {}
    for link in sorted(by_link):
        # Geometry indices come from the enumeration: geometries holding arrays do not
        # compare with ==, and two equal geometries on one link are still two entries.
        indexed = by_link[link]
        geoms = [g for _, g in indexed]
        name = model.link_names[link]
        counts = _split(geoms, spheres_per_link, name) if spheres_per_link else None
        for gi, (gidx, g) in enumerate(indexed):
            if counts is None:
                c, r, p = _fit_to_protrusion(g, protrusion_target, max_spheres, cache, name)
            else:
                c, r = _cached_enclose(g, counts[gi], None, cache, name)
                p = protrusion(g, c, r)
            prot[gidx] = p
            c_link = c @ g.origin[:3, :3].T + g.origin[:3, 3]
            links.append(np.full(len(r), link))
            geo.append(np.full(len(r), gidx))
            centres.append(c_link)
            radii.append(r)
    if not links:
        return LinkSpheres(np.zeros(0, int), np.zeros((0, 3)), np.zeros(0), prot, np.zeros(0, int))
    return LinkSpheres(
        np.concatenate(links), np.concatenate(centres), np.concatenate(radii), prot, np.concatenate(geo)
    )


def _split(geoms, total: int, name: str) -> list[int]:
    if total < len(geoms):
        raise ConfigError(
            f"link {name!r} has {len(geoms)} collision geometries, more than spheres_per_link",
            key="visibility.spheres_per_link",
            value=total,
        )
    vol = np.array([_volume(g) for g in geoms])
    share = np.maximum(1, np.floor(total * vol / vol.sum())).astype(int)
    return [int(s) for s in share]


def write_sphere_urdf(model, spheres: LinkSpheres, path: Path) -> Path:
    """The URDF with each moving link's collision and visual geometry replaced by its
    spheres (same joints), for a look in Drake or PyBullet. Links with no spheres (the
    fixed obstacles) keep their elements as they are."""
    import xml.etree.ElementTree as ET

    root = ET.parse(model.file).getroot()
    with_spheres = set(int(i) for i in spheres.link)
    for link in root.findall("link"):
        name = link.get("name")
        li = model.link_names.index(name) if name in model.link_names else -1
        if li not in with_spheres:
            continue
        for tag in ("collision", "visual"):
            for el in link.findall(tag):
                link.remove(el)
        sel = spheres.link == li
        for c, r in zip(spheres.centre[sel], spheres.radius[sel]):
            for tag in ("collision", "visual"):
                el = ET.SubElement(link, tag)
                ET.SubElement(el, "origin", xyz=" ".join(f"{v:.9g}" for v in c), rpy="0 0 0")
                ET.SubElement(ET.SubElement(el, "geometry"), "sphere", radius=f"{r:.9g}")
    path = Path(path)
    ET.ElementTree(root).write(path, encoding="utf-8", xml_declaration=True)
    return path
