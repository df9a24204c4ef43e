"""The H-polytope toolkit: the geometry every stage and plugin shares.

A polytope is ``{x : A x <= b}`` given as arrays, ``A`` of shape (m, n) and ``b`` of
shape (m,); anything with ``.A`` and ``.b`` (a :class:`~vcc_pipeline.geometry.Region`, a
scene obstacle) passes them as they are. The functions:

- :func:`contains`: which points lie in the polytope;
- :func:`intersection`: the polytope of points in all of the given ones (rows stacked);
- :func:`chebyshev_center`: centre and radius of the largest inscribed ball, one LP
  (``scipy.optimize.linprog``, HiGHS), optionally within a box;
- :func:`is_bounded`: whether the polytope contains no ray (one LP);
- :func:`hit_and_run` and :func:`uniform_samples`: about-uniform points inside, by
  vectorised hit-and-run chains driven by an explicit ``numpy.random.Generator``;
- :func:`least_distance`: the point of least norm in a polytope (NNLS), from which the
  point of a polytope nearest to a centre in an ellipsoid's metric follows;
- :func:`clopper_pearson_lower`, :func:`clopper_pearson_upper`,
  :func:`clopper_pearson`: exact binomial confidence bounds, used for the collision and
  coverage fractions estimated from such samples.
"""

from __future__ import annotations

import numpy as np

# scipy.optimize and scipy.stats are imported where they are used: importing them costs
# most of a second, and `import vcc_pipeline` (the CLI, `vcc plugins`) should not pay it.

__all__ = [
    "contains",
    "intersection",
    "chebyshev_center",
    "is_bounded",
    "hit_and_run",
    "uniform_samples",
    "least_distance",
    "clopper_pearson_lower",
    "clopper_pearson_upper",
    "clopper_pearson",
]

Bound = float | None


# -- membership and combination ---------------------------------------------------------
def contains(A: np.ndarray, b: np.ndarray, points: np.ndarray, tol: float = 0.0) -> np.ndarray:
    """Boolean mask of the rows of ``points`` (N, n) with ``A x <= b + tol``."""
    pts = np.atleast_2d(points)
    return np.all(pts @ A.T <= b + tol, axis=1)


def intersection(*polytopes: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """``(A, b)`` of the intersection of the ``(A_i, b_i)`` (their rows stacked in order)."""
    if not polytopes:
        raise ValueError("intersection of no polytopes")
    dims = {np.shape(A)[1] for A, _ in polytopes}
    if len(dims) != 1:
        raise ValueError(f"polytopes of different dimensions {sorted(dims)}")
    return (
        np.vstack([A for A, _ in polytopes]),
        np.concatenate([np.asarray(b, dtype=float) for _, b in polytopes]),
    )


# -- linear programs --------------------------------------------------------------------
def chebyshev_center(
    A: np.ndarray,
    b: np.ndarray,
    *,
    box: tuple[np.ndarray, np.ndarray] | None = None,
    radius_bounds: tuple[Bound, Bound] = (0.0, None),
    unit_rows: bool = False,
) -> tuple[np.ndarray, float] | None:
    """Centre and radius of the largest ball in ``{A x <= b}``: the LP
    ``max r`` s.t. ``a_i . x + ||a_i|| r <= b_i`` (HiGHS).

    ``box = (lower, upper)`` adds the faces of that box (after the rows of ``A``).
    ``radius_bounds`` bounds ``r``: the default ``(0, None)`` makes an empty polytope
    infeasible; ``(None, None)`` gives, for an empty one, the point that violates the
    faces least (a negative radius); an upper bound keeps the LP bounded for an
    unbounded polytope. ``unit_rows`` says the rows of ``A`` have unit length, so
    ``||a_i||`` is taken as exactly 1. Returns ``(centre, radius)``, or ``None`` when
    the LP has no optimum (infeasible or unbounded). A radius of 0 means the polytope
    has no interior.
    """
    from scipy.optimize import linprog

    A = np.asarray(A, dtype=float)
    b = np.asarray(b, dtype=float)
    n = A.shape[1]
    if box is not None:
        lower, upper = box
        A = np.vstack([A, np.eye(n), -np.eye(n)])
        b = np.concatenate([b, upper, -lower])
    scale = np.ones(A.shape[0]) if unit_rows else np.linalg.norm(A, axis=1)
    cost = np.zeros(n + 1)
    cost[-1] = -1.0
    res = linprog(
        cost,
        A_ub=np.hstack([A, scale[:, None]]),
        b_ub=b,
        bounds=[(None, None)] * n + [radius_bounds],
        method="highs",
    )
    if res.status != 0 or res.x is None:
        return None
    return res.x[:n], float(res.x[-1])


def is_bounded(A: np.ndarray) -> bool:
    """Whether every non-empty ``{A x <= b}`` is bounded (contains no ray).

    By Stiemke's lemma that holds iff ``A`` has full column rank and some ``y > 0`` has
    ``A^T y = 0``; one LP finds such a ``y >= 1`` (any ``y > 0`` scales to one)."""
    from scipy.optimize import linprog

    A = np.asarray(A, dtype=float)
    m, n = A.shape
    if m <= n or np.linalg.matrix_rank(A) < n:
        return False
    res = linprog(np.zeros(m), A_eq=A.T, b_eq=np.zeros(n), bounds=(1, None), method="highs")
    return res.status == 0


def least_distance(G: np.ndarray, h: np.ndarray) -> np.ndarray | None:
    """``argmin ||y||`` subject to ``G y <= h``, by NNLS (Lawson & Hanson's LDP, ch. 23);
    ``None`` when the set is empty.

    The point of ``{A x <= b}`` nearest to ``c`` in the metric of ``E = L L^T`` is
    ``x = c + L^{-T} y`` with ``y = least_distance(A L^{-T}, b - A c)`` (``y = L^T (x - c)``).
    """
    from scipy.optimize import nnls

    # LDP: min ||y|| s.t. P y >= q with P = -G, q = -h. Solve the NNLS
    # min_{u >= 0} ||[P^T; q^T] u - e_{n+1}||; with residual r, y = -r[:n] / r[n].
    # A zero residual means the set is empty.
    n = G.shape[1]
    M = np.vstack([-G.T, -h[None, :]])
    f = np.zeros(n + 1)
    f[n] = 1.0
    try:
        u, _ = nnls(M, f)
    except RuntimeError:
        return None
    r = M @ u - f
    if not abs(r[n]) > 1e-14:
        return None
    return -r[:n] / r[n]


# -- sampling ---------------------------------------------------------------------------
def _hit_and_run_step(A: np.ndarray, b: np.ndarray, x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One hit-and-run move of every row of ``x``: a uniform direction, then a uniform
    point on the chord of the polytope through ``x`` in that direction."""
    d = rng.normal(size=x.shape)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    slack = np.maximum(b[None, :] - x @ A.T, 0.0)  # a point outside by round-off stays put
    ad = d @ A.T
    with np.errstate(divide="ignore", invalid="ignore"):
        t = slack / ad
    hi = np.where(ad > 0, t, np.inf).min(axis=1)
    lo = np.where(ad < 0, t, -np.inf).max(axis=1)
    if not (np.all(np.isfinite(hi)) and np.all(np.isfinite(lo))):
        raise ValueError("the region is unbounded")
    return x + rng.uniform(lo, hi)[:, None] * d


def hit_and_run(
    A: np.ndarray, b: np.ndarray, start: np.ndarray, steps: int, rng: np.random.Generator, chains: int = 1
) -> np.ndarray:
    """``chains`` hit-and-run chains in the bounded polytope ``{A x <= b}``, all started
    at the point ``start`` (n,) inside it, after ``steps`` moves each: (chains, n).
    Raises ``ValueError`` when a chord is unbounded."""
    A = np.asarray(A, dtype=float)
    b = np.asarray(b, dtype=float)
    x = np.repeat(np.asarray(start, dtype=float)[None, :], chains, axis=0)
    for _ in range(steps):
        x = _hit_and_run_step(A, b, x, rng)
    return x


def uniform_samples(
    A: np.ndarray,
    b: np.ndarray,
    count: int,
    rng: np.random.Generator,
    *,
    start: np.ndarray | None = None,
    chains: int = 64,
    thin: int | None = None,
    burn: int | None = None,
) -> np.ndarray:
    """About-uniform points (count, n) in a bounded, full-dimensional ``{A x <= b}``.

    ``chains`` hit-and-run chains start at ``start`` (default: the Chebyshev centre),
    take ``burn`` (default ``20 n``) moves, then emit a point every ``thin`` (default
    ``n``) moves. Raises ``ValueError`` when the polytope is empty, flat or unbounded.
    """
    A = np.asarray(A, dtype=float)
    b = np.asarray(b, dtype=float)
    n = A.shape[1]
    if start is None:
        ball = chebyshev_center(A, b)
        if ball is None or ball[1] <= 0:
            raise ValueError("the region is empty or has no interior")
        start = ball[0]
    thin = thin or n
    burn = 20 * n if burn is None else burn
    chains = max(1, min(chains, count))
    x = np.repeat(np.asarray(start, dtype=float)[None, :], chains, axis=0)
    per_chain = -(-count // chains)
    out = []
    for step in range(burn + per_chain * thin):
        x = _hit_and_run_step(A, b, x, rng)
        if step >= burn and (step - burn) % thin == thin - 1:
            out.append(x.copy())
    return np.concatenate(out)[:count] if out else np.zeros((0, n))


# -- confidence bounds ------------------------------------------------------------------
def clopper_pearson_lower(successes: int, trials: int, confidence: float) -> float:
    """One-sided Clopper-Pearson lower confidence bound on a binomial proportion."""
    from scipy.stats import beta

    if trials <= 0 or successes <= 0:
        return 0.0
    return float(beta.ppf(1.0 - confidence, successes, trials - successes + 1))


def clopper_pearson_upper(successes: int, trials: int, confidence: float) -> float:
    """One-sided Clopper-Pearson upper confidence bound on a binomial proportion."""
    from scipy.stats import beta

    if trials <= 0 or successes >= trials:
        return 1.0
    return float(beta.ppf(confidence, successes + 1, trials - successes))


def clopper_pearson(successes: int, trials: int, confidence: float) -> tuple[float, float]:
    """Two-sided Clopper-Pearson interval at ``confidence`` (each tail ``(1 - confidence) / 2``)."""
    tail = (1.0 + confidence) / 2.0
    return (clopper_pearson_lower(successes, trials, tail), clopper_pearson_upper(successes, trials, tail))
