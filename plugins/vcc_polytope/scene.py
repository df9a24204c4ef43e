"""Polytope scenes: a box domain in R^n and convex obstacles (boxes or H-polytopes).

The file format (TOML; see ``docs/polytope-scenes.md``)::

    [domain]
    lower = [0.0, 0.0]
    upper = [10.0, 10.0]

    [[obstacles]]                 # an axis-aligned box (flat boxes allowed)
    name = "wall"                 # optional
    lower = [1.0, 1.0]
    upper = [2.0, 3.0]

    [[obstacles]]                 # a general H-polytope {x : A x <= b}
    A = [[1.0, 0.0], [0.0, 1.0], [-1.0, -1.0]]
    b = [4.0, 4.0, -6.0]

:func:`load_scene` validates every key strictly (one :class:`~vcc_pipeline.errors.SceneError`
naming the file, the key path, the bad value and what is allowed), clips every obstacle
to the domain, drops the obstacles that are empty or do not meet the domain's interior,
and computes each obstacle's vertices. Obstacles are closed sets.
"""

from __future__ import annotations

import itertools
import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import HalfspaceIntersection, QhullError

from vcc_pipeline.errors import SceneError
from vcc_pipeline.polytope import chebyshev_center

__all__ = [
    "Obstacle",
    "SourceObstacle",
    "DroppedObstacle",
    "PolytopeScene",
    "load_scene",
    "scene_from_dict",
    "build_scene",
    "scene_to_toml",
]

_TOP_KEYS = ("domain", "obstacles")
_DOMAIN_KEYS = ("lower", "upper")
_OBSTACLE_KEYS = ("name", "lower", "upper", "A", "b")

#: An obstacle whose largest inscribed ball (inside the domain) has a radius below this
#: fraction of the scene scale counts as having an empty interior.
_FLAT_RELATIVE = 1e-7


@dataclass(frozen=True)
class SourceObstacle:
    """An obstacle as written in the scene file (before clipping), validated.

    ``kind`` is ``"box"`` (``lower``/``upper`` set) or ``"polytope"`` (``A``/``b`` set,
    rows normalised to unit length). ``index`` is its position among ``[[obstacles]]``
    (counting from 0).
    """

    kind: str
    index: int
    name: str
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    A: np.ndarray | None = None
    b: np.ndarray | None = None


@dataclass(frozen=True)
class Obstacle:
    """An obstacle clipped to the domain: the closed set ``{x : A x <= b}``.

    Rows of ``A`` have unit length. For a box, ``A, b`` are its 2n faces; for an
    H-polytope, its own rows plus the domain faces it reaches. ``vertices`` (V, n) are the
    vertices of the clipped obstacle. ``index`` is its position in the scene file.
    """

    A: np.ndarray
    b: np.ndarray
    vertices: np.ndarray
    name: str
    kind: str
    index: int

    @property
    def num_facets(self) -> int:
        return int(self.A.shape[0])


@dataclass(frozen=True)
class DroppedObstacle:
    """An obstacle left out because it does not meet the inside of the domain."""

    index: int
    name: str
    reason: str


@dataclass(frozen=True, eq=False)
class PolytopeScene:
    """A box domain ``[lower, upper]`` and its (clipped) convex obstacles.

    Besides the per-obstacle list, the stacked arrays serve vectorised queries:
    ``facet_A`` (F, n), ``facet_b`` (F,) with obstacle ``k`` owning the facet rows
    ``facet_start[k]:facet_start[k + 1]``; ``vertices`` (V, n) with obstacle ``k`` owning
    ``vertex_start[k]:vertex_start[k + 1]``; ``bbox_lower``/``bbox_upper`` (N, n).
    ``padding`` is how far the obstacles' faces were pushed out (see :meth:`padded`).
    """

    lower: np.ndarray
    upper: np.ndarray
    obstacles: list[Obstacle]
    dropped: list[DroppedObstacle] = field(default_factory=list)
    sources: list[SourceObstacle] = field(default_factory=list)
    file: str = "<scene>"
    padding: float = 0.0

    @property
    def dimension(self) -> int:
        return int(self.lower.shape[0])

    @property
    def num_obstacles(self) -> int:
        return len(self.obstacles)

    @property
    def num_dropped(self) -> int:
        return len(self.dropped)

    @property
    def scale(self) -> float:
        """Size of the coordinates: ``max(1, max |domain bound|)``, for tolerances."""
        return float(max(1.0, np.max(np.abs(np.concatenate([self.lower, self.upper])))))

    @cached_property
    def facet_A(self) -> np.ndarray:
        return _stack([o.A for o in self.obstacles], (0, self.dimension))

    @cached_property
    def facet_b(self) -> np.ndarray:
        return _stack([o.b for o in self.obstacles], (0,))

    @cached_property
    def facet_start(self) -> np.ndarray:
        return _offsets([o.A.shape[0] for o in self.obstacles])

    @cached_property
    def vertices(self) -> np.ndarray:
        return _stack([o.vertices for o in self.obstacles], (0, self.dimension))

    @cached_property
    def vertices_t(self) -> np.ndarray:
        """``vertices.T`` as a contiguous (n, V) array (for BLAS-free products)."""
        return np.ascontiguousarray(self.vertices.T)

    @cached_property
    def vertex_start(self) -> np.ndarray:
        return _offsets([o.vertices.shape[0] for o in self.obstacles])

    @cached_property
    def bbox_lower(self) -> np.ndarray:
        return _stack([o.vertices.min(axis=0)[None] for o in self.obstacles], (0, self.dimension))

    @cached_property
    def bbox_upper(self) -> np.ndarray:
        return _stack([o.vertices.max(axis=0)[None] for o in self.obstacles], (0, self.dimension))

    @cached_property
    def is_box(self) -> np.ndarray:
        return np.array([o.kind == "box" for o in self.obstacles], dtype=bool)

    def padded(self, padding: float) -> PolytopeScene:
        """The scene with every obstacle face pushed out by ``padding`` (>= 0).

        Row ``a x <= b`` becomes ``a x <= b + padding * ||a||`` (boxes grow by ``padding``
        on every side); the padded obstacles are clipped to the domain again, so an
        obstacle just outside the domain may enter it.
        """
        padding = float(padding)
        if not (math.isfinite(padding) and padding >= 0):
            raise ValueError(f"padding must be a finite number >= 0, got {padding}")
        if padding == self.padding:
            return self
        return build_scene(self.lower, self.upper, self.sources, file=self.file, padding=padding)

    def summary(self) -> str:
        boxes = int(self.is_box.sum()) if self.obstacles else 0
        text = (
            f"{self.file}: {self.dimension}-D domain {self.lower.tolist()} .. "
            f"{self.upper.tolist()}, {self.num_obstacles} obstacles ({boxes} boxes, "
            f"{self.num_obstacles - boxes} H-polytopes)"
        )
        if self.dropped:
            text += f", {self.num_dropped} dropped (outside the domain or empty)"
        return text


# -- loading and validation -------------------------------------------------------------
def load_scene(path: str | Path) -> PolytopeScene:
    """Read, validate and build a polytope scene file; raises SceneError."""
    path = Path(path)
    if not path.exists():
        raise SceneError(f"{path}: scene file not found")
    if not path.is_file():
        raise SceneError(f"{path}: not a file (expected a polytope scene .toml file)")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(f"{path}: cannot read the scene file: {exc}") from exc
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{path}: not valid TOML: {exc}") from exc
    return scene_from_dict(data, file=str(path))


def scene_from_dict(data: Mapping[str, Any], *, file: str = "<scene>") -> PolytopeScene:
    """Validate parsed TOML (a dict) and build the scene; raises SceneError."""
    v = _Validator(file)
    if not isinstance(data, Mapping):
        v.fail("", data, "expected a table", "a TOML document")
    v.keys("", data, _TOP_KEYS)
    if "domain" not in data:
        v.fail("domain", None, "required table is missing", "[domain] with lower = [...] and upper = [...]")
    domain = data["domain"]
    if not isinstance(domain, Mapping):
        v.fail("domain", domain, "expected a table", "[domain] with lower and upper")
    v.keys("domain", domain, _DOMAIN_KEYS)
    for key in _DOMAIN_KEYS:
        if key not in domain:
            v.fail(f"domain.{key}", None, "required key is missing", "an array of numbers")
    lower = v.vector("domain.lower", domain["lower"])
    n = lower.shape[0]
    if n < 2:
        v.fail(
            "domain.lower", domain["lower"], "the dimension must be at least 2", "an array of n >= 2 numbers"
        )
    upper = v.vector("domain.upper", domain["upper"], n)
    bad = np.flatnonzero(~(lower < upper))
    if bad.size:
        k = int(bad[0])
        v.fail(
            f"domain.upper[{k}]",
            domain["upper"][k],
            f"domain upper bound must exceed the lower bound {_num(lower[k])} on axis {k}",
            f"a number > {_num(lower[k])}",
        )

    raw = data.get("obstacles", [])
    if isinstance(raw, Mapping) or not isinstance(raw, list) or not all(isinstance(o, Mapping) for o in raw):
        v.fail(
            "obstacles",
            raw,
            "expected an array of tables",
            "[[obstacles]] tables, each a box (lower, upper) or an H-polytope (A, b)",
        )
    sources = [v.obstacle(i, o, n) for i, o in enumerate(raw)]
    return build_scene(lower, upper, sources, file=file, padding=0.0, check_flat=True)


class _Validator:
    def __init__(self, file: str) -> None:
        self.file = file

    def fail(self, key: str, value: object, message: str, allowed: str | None = None):
        where = self.file
        if key:
            where += f": {key}" + (f" = {_show(value)}" if value is not None else "")
        text = f"{where}: {message}"
        if allowed:
            text += f" (allowed: {allowed})"
        raise SceneError(text)

    def keys(self, path: str, table: Mapping, allowed: Sequence[str]) -> None:
        for key in table:
            if key not in allowed:
                full = f"{path}.{key}" if path else str(key)
                self.fail(full, None, "unknown key", ", ".join(allowed))

    def number(self, key: str, value: object) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(key, value, "expected a number", "a finite number")
        if not math.isfinite(value):
            self.fail(key, value, "expected a finite number", "a finite number")
        return float(value)

    def vector(self, key: str, value: object, n: int | None = None) -> np.ndarray:
        want = f"an array of {n} numbers" if n is not None else "an array of numbers"
        if not isinstance(value, list):
            self.fail(key, value, "expected an array", want)
        if n is not None and len(value) != n:
            self.fail(key, value, f"expected {n} numbers (the domain's dimension), got {len(value)}", want)
        return np.array([self.number(f"{key}[{i}]", x) for i, x in enumerate(value)], dtype=float)

    def obstacle(self, i: int, table: Mapping, n: int) -> SourceObstacle:
        path = f"obstacles[{i}]"
        self.keys(path, table, _OBSTACLE_KEYS)
        name = table.get("name", f"obstacle{i}")
        if not isinstance(name, str):
            self.fail(f"{path}.name", name, "expected a string", "a string")
        box = [k for k in ("lower", "upper") if k in table]
        hpoly = [k for k in ("A", "b") if k in table]
        if box and hpoly:
            self.fail(
                path,
                None,
                f"has both box keys ({', '.join(box)}) and H-polytope keys ({', '.join(hpoly)})",
                "either lower and upper (a box) or A and b (an H-polytope)",
            )
        if not box and not hpoly:
            self.fail(
                path,
                None,
                "has neither box nor H-polytope keys",
                "either lower and upper (a box) or A and b (an H-polytope)",
            )
        if box:
            return self.box(i, path, name, table, n)
        return self.hpolytope(i, path, name, table, n)

    def box(self, i: int, path: str, name: str, table: Mapping, n: int) -> SourceObstacle:
        for k in ("lower", "upper"):
            if k not in table:
                self.fail(
                    f"{path}.{k}",
                    None,
                    "required key is missing (a box needs lower and upper)",
                    f"an array of {n} numbers",
                )
        lo = self.vector(f"{path}.lower", table["lower"], n)
        hi = self.vector(f"{path}.upper", table["upper"], n)
        bad = np.flatnonzero(lo > hi)
        if bad.size:
            k = int(bad[0])
            self.fail(
                f"{path}.upper[{k}]",
                table["upper"][k],
                f"box upper bound is below its lower bound {_num(lo[k])} on axis {k}",
                f"a number >= {_num(lo[k])} (flat boxes allowed)",
            )
        return SourceObstacle("box", i, name, lower=lo, upper=hi)

    def hpolytope(self, i: int, path: str, name: str, table: Mapping, n: int) -> SourceObstacle:
        for k in ("A", "b"):
            if k not in table:
                self.fail(
                    f"{path}.{k}",
                    None,
                    "required key is missing (an H-polytope needs A and b)",
                    "A: an array of m >= 1 rows of n numbers; b: m numbers",
                )
        A_raw = table["A"]
        want = f"an array of m >= 1 rows, each an array of {n} numbers"
        if not isinstance(A_raw, list) or len(A_raw) == 0:
            self.fail(f"{path}.A", A_raw, "expected a non-empty array of rows", want)
        rows = []
        for r, row in enumerate(A_raw):
            if not isinstance(row, list):
                self.fail(f"{path}.A[{r}]", row, "expected a row (an array of numbers)", want)
            if len(row) != n:
                self.fail(
                    f"{path}.A[{r}]",
                    row,
                    f"expected {n} numbers (the domain's dimension), got {len(row)}",
                    want,
                )
            rows.append([self.number(f"{path}.A[{r}][{c}]", x) for c, x in enumerate(row)])
        A = np.array(rows, dtype=float)
        m = A.shape[0]
        b_raw = table["b"]
        if not isinstance(b_raw, list) or len(b_raw) != m:
            got = f"{len(b_raw)} numbers" if isinstance(b_raw, list) else "not an array"
            self.fail(
                f"{path}.b",
                b_raw,
                f"expected {m} numbers (one per row of A), got {got}",
                f"an array of {m} numbers",
            )
        b = np.array([self.number(f"{path}.b[{r}]", x) for r, x in enumerate(b_raw)])
        norms = np.linalg.norm(A, axis=1)
        zero = np.flatnonzero(norms == 0)
        if zero.size:
            r = int(zero[0])
            self.fail(
                f"{path}.A[{r}]", A_raw[r], "a row of A is zero", "rows with at least one non-zero entry"
            )
        return SourceObstacle("polytope", i, name, A=A / norms[:, None], b=b / norms)


# -- building: clipping, vertices -------------------------------------------------------
def build_scene(
    lower: np.ndarray,
    upper: np.ndarray,
    sources: Sequence[SourceObstacle],
    *,
    file: str = "<scene>",
    padding: float = 0.0,
    check_flat: bool = False,
) -> PolytopeScene:
    """Clip validated source obstacles (padded by ``padding``) to the domain.

    Obstacles that are empty or meet the domain only on its boundary are dropped (and
    listed in ``dropped``). With ``check_flat``, an H-polytope whose part inside the
    domain has an empty interior is a SceneError (it would block nothing of positive
    volume yet make every segment through it collide; a flat box says so explicitly).
    """
    lower = np.asarray(lower, dtype=float)
    upper = np.asarray(upper, dtype=float)
    n = lower.shape[0]
    scale = float(max(1.0, np.max(np.abs(np.concatenate([lower, upper])))))
    dom_A = np.vstack([np.eye(n), -np.eye(n)])
    dom_b = np.concatenate([upper, -lower])
    obstacles: list[Obstacle] = []
    dropped: list[DroppedObstacle] = []
    for src in sources:
        if src.kind == "box":
            out = _clip_box(src, lower, upper, padding, dom_A)
        else:
            out = _clip_polytope(src, lower, upper, padding, (dom_A, dom_b), scale, check_flat, file)
        (obstacles if isinstance(out, Obstacle) else dropped).append(out)
    return PolytopeScene(
        lower=lower.copy(),
        upper=upper.copy(),
        obstacles=obstacles,
        dropped=dropped,
        sources=list(sources),
        file=file,
        padding=float(padding),
    )


def _clip_box(src: SourceObstacle, lower, upper, padding: float, dom_A) -> Obstacle | DroppedObstacle:
    """A box obstacle grown by ``padding`` and clipped to the domain, or why it is dropped."""
    lo = src.lower - padding
    hi = src.upper + padding
    clo = np.maximum(lo, lower)
    chi = np.minimum(hi, upper)
    if np.any(clo > chi):
        return DroppedObstacle(src.index, src.name, "outside the domain")
    if np.any((clo == chi) & (lo < hi)):
        return DroppedObstacle(src.index, src.name, "meets the domain only on its boundary")
    A = dom_A.copy()
    b = np.concatenate([chi, -clo])
    verts = np.unique(np.array(list(itertools.product(*zip(clo, chi)))), axis=0)
    return Obstacle(A, b, verts, src.name, "box", src.index)


def _clip_polytope(
    src: SourceObstacle, lower, upper, padding: float, domain, scale: float, check_flat: bool, file: str
) -> Obstacle | DroppedObstacle:
    """An H-polytope obstacle grown by ``padding`` and clipped to the domain (its
    vertices by Qhull), or why it is dropped."""
    dom_A, dom_b = domain
    A_own, b_own = src.A, src.b + padding  # rows have unit length
    A = np.vstack([A_own, dom_A])
    b = np.concatenate([b_own, dom_b])
    center, radius = _chebyshev(A, b)
    if center is None:
        # Empty inside the domain; say whether it is empty altogether.
        far = _chebyshev(A_own, b_own, box=(lower - 10 * scale, upper + 10 * scale))[0]
        reason = "outside the domain" if far is not None else "empty (A x <= b has no solution)"
        return DroppedObstacle(src.index, src.name, reason)
    if radius <= _FLAT_RELATIVE * scale:
        span = upper - lower
        _, r_big = _chebyshev(A_own, b_own, box=(lower - span, upper + span))
        if r_big is not None and r_big > _FLAT_RELATIVE * scale:
            return DroppedObstacle(src.index, src.name, "meets the domain only on its boundary")
        if check_flat:
            raise SceneError(
                f"{file}: obstacles[{src.index}] ({src.name!r}): the H-polytope "
                f"A x <= b has an empty interior inside the domain (it is flat or "
                f"a single point); give it some thickness, or write a flat obstacle "
                f"as a box with lower = upper on one axis"
            )
        return DroppedObstacle(src.index, src.name, "empty interior")
    try:
        hs = HalfspaceIntersection(np.hstack([A, -b[:, None]]), center)
    except QhullError as exc:
        raise SceneError(
            f"{file}: obstacles[{src.index}] ({src.name!r}): cannot compute the "
            f"vertices of the H-polytope (Qhull: {str(exc).splitlines()[0]}); "
            f"check A and b, or give the obstacle more thickness"
        ) from exc
    verts = _dedupe(hs.intersections, 1e-10 * scale)
    # Keep the domain faces the clipped obstacle reaches (others are redundant).
    s = verts @ dom_A.T - dom_b
    touch = np.any(s >= -1e-7 * scale, axis=0)
    A_clip = np.vstack([A_own, dom_A[touch]])
    b_clip = np.concatenate([b_own, dom_b[touch]])
    return Obstacle(A_clip, b_clip, verts, src.name, "polytope", src.index)


def _chebyshev(A, b, box=None):
    """Centre and radius of the largest ball in {A x <= b} (a negative radius: the
    point violating the faces least), or (None, None) when the set is empty beyond a
    relative tolerance. ``box`` bounds it further (lower, upper)."""
    ball = chebyshev_center(A, b, box=box, radius_bounds=(None, None))
    scale = np.abs(b if box is None else np.concatenate([b, box[0], box[1]])).max()
    if ball is None or ball[1] < -1e-9 * max(1.0, scale):
        return None, None
    return ball


def _dedupe(points: np.ndarray, tol: float) -> np.ndarray:
    """The points with near-duplicates (within ``tol`` in every coordinate) removed."""
    pts = points[np.lexsort(points.T[::-1])]
    keep: list[int] = []
    for i in range(pts.shape[0]):
        if not keep or np.min(np.max(np.abs(pts[keep] - pts[i]), axis=1)) > tol:
            keep.append(i)
    return pts[keep]


def _stack(arrays: list[np.ndarray], empty_shape: tuple[int, ...]) -> np.ndarray:
    if not arrays:
        return np.zeros(empty_shape)
    return np.concatenate(arrays, axis=0)


def _offsets(counts: list[int]) -> np.ndarray:
    return np.concatenate([[0], np.cumsum(counts, dtype=np.int64)]).astype(np.int64)


def _num(x: float) -> str:
    return repr(float(x))


def _show(value: object) -> str:
    text = repr(value) if isinstance(value, str) else str(value)
    return text if len(text) <= 80 else text[:77] + "..."


# -- writing ------------------------------------------------------------------------------
def scene_to_toml(
    lower: Sequence[float],
    upper: Sequence[float],
    obstacles: Sequence[Mapping[str, Any]],
    *,
    header: str = "",
) -> str:
    """A polytope scene file's text. ``obstacles`` are dicts with ``lower``/``upper`` or
    ``A``/``b`` and an optional ``name``; ``header`` lines become ``#`` comments."""
    out = []
    for line in header.splitlines():
        out.append(f"# {line}".rstrip())
    if out:
        out.append("")
    out += ["[domain]", f"lower = {_arr(lower)}", f"upper = {_arr(upper)}"]
    for ob in obstacles:
        out += ["", "[[obstacles]]"]
        if "name" in ob:
            out.append(f"name = {_str(ob['name'])}")
        if "A" in ob:
            out.append("A = [" + ", ".join(_arr(r) for r in ob["A"]) + "]")
            out.append(f"b = {_arr(ob['b'])}")
        else:
            out.append(f"lower = {_arr(ob['lower'])}")
            out.append(f"upper = {_arr(ob['upper'])}")
    return "\n".join(out) + "\n"


def _arr(values: Sequence[float]) -> str:
    return "[" + ", ".join(_fmt(v) for v in values) + "]"


def _fmt(x: float) -> str:
    x = float(x)
    if x == 0:
        x = 0.0  # no "-0.0"
    return repr(x)


def _str(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'
