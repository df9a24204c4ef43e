"""Ellipsoid ``mvee``: the minimum-volume ellipsoid around each clique's points.

For a clique with points x_1..x_m the backend returns ``{x : (x-c)^T E (x-c) <= 1}``
of least volume containing them all.

* Default solver: Khachiyan's first-order method on the dual
  ``max log det sum_i u_i q_i q_i^T`` over the simplex (``q_i = (x_i, 1)``) with the
  Todd-Yildirim away steps and the Kumar-Yildirim initial support. Once the weights
  are nearly optimal, Newton steps on their support finish the job (the coordinate
  steps alone need thousands of iterations when many points lie near the boundary;
  with the polish a 150-point 7-D clique takes about 500 iterations, ~3 ms). It stops
  when the weights are ``tolerance``-approximately optimal (every
  ``omega_i <= (1+tol)(d+1)`` and every supporting ``omega_i >= (1-tol)(d+1)``); the
  ellipsoid is then scaled so that the farthest point lies exactly on its boundary,
  so it always contains every point and its volume is within a factor
  ``(1+tol)^(d/2)`` of the optimum.
* ``solver = "cvxpy"``: the log-det program ``max log det A s.t. ||A x_i + b|| <= 1``
  with CVXPY and Clarabel (tolerances 1e-9), a cross-check, about ten times slower.

Degenerate cliques (fewer than n+1 affinely independent points: collinear, coplanar,
duplicates, a single point) are handled in the points' affine hull, found by SVD: the
MVEE is computed there (in whitened coordinates), and every semi-axis is raised to at
least ``max(degenerate_radius * extent, min_radius)`` where ``extent`` is the largest
semi-axis inside the hull: directions missing from the hull get exactly this radius,
and so do directions thinner than it (raising semi-axes only grows the ellipsoid, so it
still contains the clique; E's condition number stays below 1/degenerate_radius^2).
A single point (or duplicates of one) gives the ball of radius ``min_radius``. No
clique is dropped.

If the centre is in collision, the ellipsoid is recentred on the clique point nearest
to it in the ellipsoid's metric, keeping ``E``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from vcc_pipeline import Ellipsoid, StageError, param

__all__ = [
    "MinVolumeEllipsoid",
    "MinVolumeEllipsoidParams",
    "KhachiyanResult",
    "khachiyan_mvee",
    "cvxpy_mvee",
    "mvee",
]

_STAGE = "ellipsoid"
_NAME = "mvee"


@dataclass(frozen=True)
class MinVolumeEllipsoidParams:
    solver: Literal["khachiyan", "cvxpy"] = param(
        "khachiyan",
        "khachiyan: first-order method with away steps (numpy, fast); cvxpy: the "
        "log-det program solved by Clarabel (a cross-check)",
    )
    tolerance: float = param(
        1e-7,
        "khachiyan: relative optimality tolerance on the weights; the volume is within "
        "a factor (1 + tolerance)^(n/2) of the minimum",
        gt=0,
        lt=1,
    )
    max_iterations: int = param(
        100000,
        "khachiyan: iteration cap (the result stays a valid enclosing ellipsoid)",
        ge=1,
    )
    rank_tolerance: float = param(
        1e-6,
        "a direction is missing from a clique's affine hull when its singular value is "
        "below rank_tolerance times the largest",
        gt=0,
        lt=1,
    )
    degenerate_radius: float = param(
        0.01,
        "smallest semi-axis, relative to the largest: directions missing from a "
        "clique's affine hull (and thinner ones) get this radius",
        gt=0,
        le=1,
    )
    min_radius: float = param(
        1e-4,
        "absolute floor on every semi-axis (configuration units), e.g. the radius of "
        "the ball returned for a single point",
        gt=0,
    )
    recenter: bool = param(
        True,
        "if the centre collides, move it to the clique point nearest to it in the "
        "ellipsoid's metric (E kept)",
    )


@dataclass(frozen=True)
class KhachiyanResult:
    center: np.ndarray
    matrix: np.ndarray
    weights: np.ndarray
    iterations: int
    converged: bool


def _initial_support(z: np.ndarray) -> np.ndarray:
    """Kumar-Yildirim initial support: at most 2d points whose differences span R^d
    (for full-dimensional ``z``), the extremes along successive orthogonal directions."""
    m, d = z.shape
    chosen: list[int] = []
    basis = np.zeros((d, 0))
    for _ in range(d):
        # The coordinate axis with the largest component orthogonal to the span so far.
        resid = np.eye(d) - basis @ basis.T
        norms = np.linalg.norm(resid, axis=0)
        b = resid[:, int(np.argmax(norms))]
        proj = z @ b
        hi, lo = int(np.argmax(proj)), int(np.argmin(proj))
        if proj[hi] - proj[lo] <= 0:
            break
        chosen += [hi, lo]
        diff = z[hi] - z[lo]
        diff = diff - basis @ (basis.T @ diff)
        nrm = np.linalg.norm(diff)
        if nrm <= 1e-12 * max(1.0, np.abs(z).max()):
            diff = b
            nrm = np.linalg.norm(b)
        basis = np.column_stack([basis, diff / nrm])
    return np.unique(np.asarray(chosen, dtype=np.intp))


def _newton_polish(
    q: np.ndarray, u: np.ndarray, tolerance: float, max_steps: int = 30
) -> tuple[np.ndarray, bool]:
    """Newton steps on the dual ``max log det X(u)`` over the simplex, restricted to
    the current support plus the points that violate optimality (an active-set
    method). Khachiyan's coordinate steps converge slowly when many points lie close to
    the boundary; from a nearly optimal ``u`` this converges in a few steps. Returns
    ``(u, converged)``; ``u`` never has a smaller objective than the input."""
    n1 = q.shape[1]
    lim_hi, lim_lo = n1 * (1.0 + tolerance), n1 * (1.0 - tolerance)
    u = u.copy()
    for _ in range(max_steps):
        try:
            lc = np.linalg.cholesky((q.T * u) @ q)
        except np.linalg.LinAlgError:
            return u, False
        w = np.linalg.solve(lc, q.T)
        omega = np.einsum("ij,ij->j", w, w)
        active = u > 0.0
        if omega.max() <= lim_hi and omega[active].min() >= lim_lo:
            return u, True
        phi0 = 2.0 * np.log(np.diag(lc)).sum()
        work = np.flatnonzero(active | (omega > lim_hi))
        for _attempt in range(3):
            wa = w[:, work]
            hess = (wa.T @ wa) ** 2  # minus the Hessian of log det on ``work``
            a = work.size
            kkt = np.zeros((a + 1, a + 1))
            kkt[:a, :a] = hess
            kkt[:a, a] = kkt[a, :a] = 1.0
            rhs = np.append(omega[work], 0.0)
            step = np.linalg.lstsq(kkt, rhs, rcond=None)[0][:a]
            # A point outside the support that Newton would give negative weight.
            stuck = (u[work] <= 0.0) & (step < 0.0)
            if not stuck.any():
                break
            work = work[~stuck]
        else:
            return u, False
        slope = float(omega[work] @ step)
        if not slope > 0.0:
            return u, False
        uw = u[work]
        neg = step < 0.0
        t_max = 1.0
        if neg.any():
            t_max = min(1.0, float(np.min(uw[neg] / -step[neg])))
        t = t_max
        for _ls in range(40):
            trial = u.copy()
            trial[work] = np.maximum(uw + t * step, 0.0)
            if t == t_max and t_max < 1.0:
                trial[work[neg][np.argmin(uw[neg] / -step[neg])]] = 0.0
            trial /= trial.sum()
            try:
                phi = 2.0 * np.log(np.diag(np.linalg.cholesky((q.T * trial) @ q))).sum()
            except np.linalg.LinAlgError:
                phi = -np.inf
            if phi >= phi0 + 1e-4 * t * slope:
                u = trial
                break
            t *= 0.5
        else:
            return u, False
    return u, False


def khachiyan_mvee(
    points: np.ndarray, tolerance: float = 1e-7, max_iterations: int = 100000
) -> KhachiyanResult:
    """Minimum-volume enclosing ellipsoid of full-dimensional ``points`` (m, d).

    Khachiyan's method with Todd-Yildirim away steps; once nearly optimal, Newton steps
    on the support finish the job (:func:`_newton_polish`). The points must affinely span
    R^d (use :func:`mvee` for the general case). The returned ellipsoid contains every
    point, with the farthest on its boundary.
    """
    z = np.asarray(points, dtype=float)
    m, d = z.shape
    if d == 0:
        raise ValueError("points of dimension 0")
    q = np.hstack([z, np.ones((m, 1))])  # lifted points, (m, d+1)
    n1 = d + 1
    u = np.zeros(m)
    support = _initial_support(z)
    if support.size < n1:
        support = np.arange(m)
    u[support] = 1.0 / support.size

    def fresh(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = (q.T * u) @ q
        lc = np.linalg.cholesky((x + x.T) / 2.0)
        li = np.linalg.solve(lc, np.eye(n1))
        xinv = li.T @ li
        w = li @ q.T
        return xinv, np.einsum("ij,ij->j", w, w)

    xinv, omega = fresh(u)
    converged = False
    it = 0
    refresh = 64
    polish_every = 40
    for it in range(1, max_iterations + 1):
        j = int(omega.argmax())
        k = int(np.where(u > 0.0, omega, np.inf).argmin())
        eps_plus = omega[j] / n1 - 1.0
        eps_minus = 1.0 - omega[k] / n1
        if eps_plus <= tolerance and eps_minus <= tolerance:
            converged = True
            break
        if it % polish_every == 0 and max(eps_plus, eps_minus) < 1e-2:
            u, converged = _newton_polish(q, u, tolerance)
            if converged:
                break
            xinv, omega = fresh(u)
            continue
        idx, lam, drop = _khachiyan_step(omega, u, j, k, n1, eps_plus >= eps_minus)
        # X' = (1 - lam) X + lam q q^T: Sherman-Morrison updates of X^-1 and omega.
        t = lam / (1.0 - lam)
        denom = 1.0 + t * omega[idx]
        u = (1.0 - lam) * u
        u[idx] = 0.0 if drop else u[idx] + lam
        if denom <= 1e-9 or it % refresh == 0:
            u = np.clip(u, 0.0, None)
            u /= u.sum()
            xinv, omega = fresh(u)
            continue
        g = xinv @ q[idx]
        cross = q @ g
        omega = (omega - (t / denom) * cross**2) / (1.0 - lam)
        xinv = (xinv - (t / denom) * (g[:, None] * g[None, :])) / (1.0 - lam)
    u = np.clip(u, 0.0, None)
    u /= u.sum()
    center, matrix = _ellipsoid_of_weights(z, u)
    return KhachiyanResult(center, matrix, u, it, converged)


def _khachiyan_step(
    omega: np.ndarray, u: np.ndarray, j: int, k: int, n1: int, toward: bool
) -> tuple[int, float, bool]:
    """The point to move weight to (``toward``) or away from, the step and whether the
    away step drops the point's whole weight."""
    if toward:
        return j, (omega[j] - n1) / (n1 * (omega[j] - 1.0)), False
    # Away step: move weight off the supporting point of smallest omega, possibly all
    # of it (a drop step).
    lam_min = -u[k] / (1.0 - u[k])
    lam = (omega[k] - n1) / (n1 * (omega[k] - 1.0)) if omega[k] > 1.0 else lam_min
    if lam <= lam_min:
        return k, lam_min, True
    return k, lam, False


def _ellipsoid_of_weights(z: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centre and shape matrix of the ellipsoid of the weights ``u`` on the points ``z``,
    scaled to contain every point."""
    d = z.shape[1]
    center = z.T @ u
    dz = z - center
    cov = (dz.T * u) @ dz
    evals, evecs = np.linalg.eigh((cov + cov.T) / 2.0)
    evals = np.maximum(evals, 1e-300)
    matrix = (evecs / (d * evals)) @ evecs.T
    return center, _scale_to_contain(matrix, dz, exact=True)


def cvxpy_mvee(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, str]:
    """Minimum-volume enclosing ellipsoid of full-dimensional ``points`` (m, d) by the
    log-det program solved with CVXPY and Clarabel. Returns ``(center, E, status)``;
    the ellipsoid is scaled to contain every point exactly."""
    import cvxpy as cp

    z = np.asarray(points, dtype=float)
    m, d = z.shape
    a = cp.Variable((d, d), PSD=True)
    b = cp.Variable(d)
    cons = [cp.norm(z @ a + np.ones((m, 1)) @ cp.reshape(b, (1, d), order="C"), 2, axis=1) <= 1]
    prob = cp.Problem(cp.Maximize(cp.log_det(a)), cons)
    prob.solve(
        solver=cp.CLARABEL,
        tol_gap_abs=1e-9,
        tol_gap_rel=1e-9,
        tol_feas=1e-9,
        max_iter=500,
    )
    if a.value is None:
        return np.full(d, np.nan), np.full((d, d), np.nan), str(prob.status)
    av = (a.value + a.value.T) / 2.0
    center = -np.linalg.solve(av, b.value)
    matrix = av @ av
    matrix = _scale_to_contain((matrix + matrix.T) / 2.0, z - center, exact=True)
    return center, matrix, str(prob.status)


def _scale_to_contain(matrix: np.ndarray, offsets: np.ndarray, *, exact: bool) -> np.ndarray:
    """Scale ``matrix`` so the largest ``d^T E d`` over ``offsets`` is 1 (``exact``) or
    at most 1 (only grows the ellipsoid)."""
    if offsets.shape[0] == 0:
        return matrix
    s = float(np.max(np.einsum("ij,jk,ik->i", offsets, matrix, offsets)))
    if s > 1.0 or (exact and s > 0.0):
        matrix = matrix / s
    return matrix


def mvee(
    points: np.ndarray,
    *,
    solver: str = "khachiyan",
    tolerance: float = 1e-7,
    max_iterations: int = 100000,
    rank_tolerance: float = 1e-6,
    degenerate_radius: float = 0.01,
    min_radius: float = 1e-4,
) -> tuple[np.ndarray, np.ndarray, dict]:
    """Minimum-volume ellipsoid around any set of points (m >= 1, any rank).

    Returns ``(center, E, info)``: ``E`` is symmetric positive definite, the ellipsoid
    contains every point; ``info`` has ``rank`` (of the affine hull), ``solver``,
    ``converged`` and ``status``.
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[0] == 0:
        raise ValueError(f"expected points of shape (m >= 1, n), got {pts.shape}")
    if solver not in ("khachiyan", "cvxpy"):
        raise ValueError(f"unknown solver {solver!r}; choices: 'khachiyan', 'cvxpy'")
    m, n = pts.shape
    mean = pts.mean(axis=0)
    y = pts - mean
    # Principal axes of the points; the first ``rank`` rows of vt span the affine hull.
    _, sv, vt = np.linalg.svd(y, full_matrices=True)
    smax = float(sv[0]) if sv.size else 0.0
    rank = int(np.count_nonzero(sv > rank_tolerance * smax)) if smax > 0 else 0
    info = {"rank": rank, "solver": solver, "converged": True, "status": "optimal"}
    basis = vt[:rank].T  # (n, rank)
    if rank >= 1:
        # Whitened hull coordinates (unit spread along every principal axis): the MVEE
        # is affine-equivariant and the solvers are best conditioned there.
        sigma = sv[:rank] / np.sqrt(m)
        z = (y @ basis) / sigma
        if rank == 1:
            lo, hi = float(z.min()), float(z.max())
            c_z = np.array([(lo + hi) / 2.0])
            shape_z = np.array([[((hi - lo) / 2.0) ** 2]])
        else:
            c_z, e_z = _full_rank_mvee(z, solver, tolerance, max_iterations, info)
            lam, vec = np.linalg.eigh((e_z + e_z.T) / 2.0)
            shape_z = (vec / np.clip(lam, 1e-300, None)) @ vec.T  # E_z^-1
        center_hull = sigma * c_z
        # Shape matrix E^-1 in hull coordinates: its large eigenvalues (the semi-axes
        # that matter) come out accurate however thin the clique is.
        shape_hull = sigma[:, None] * shape_z * sigma[None, :]
        evals, evecs = np.linalg.eigh((shape_hull + shape_hull.T) / 2.0)
        axes_hull = np.sqrt(np.clip(evals, 0.0, None))
        extent = float(axes_hull.max())
        dirs_hull = basis @ evecs
    else:
        center_hull = np.zeros(0)
        axes_hull = np.zeros(0)
        extent = 0.0
        dirs_hull = np.zeros((n, 0))
    # Every semi-axis at least ``radius``: directions missing from the hull get it, and
    # so do very thin ones (this bounds E's condition number by 1/degenerate_radius^2).
    radius = max(degenerate_radius * extent, min_radius)
    axes = np.maximum(np.concatenate([axes_hull, np.full(n - rank, radius)]), radius)
    dirs = np.column_stack([dirs_hull, vt[rank:].T])
    center = mean + basis @ center_hull
    matrix = (dirs / axes**2) @ dirs.T
    matrix = (matrix + matrix.T) / 2.0
    # Residual spread off the hull (below rank_tolerance) and rounding: grow to contain.
    matrix = _scale_to_contain(matrix, pts - center, exact=False)
    return center, matrix, info


def _full_rank_mvee(
    z: np.ndarray, solver: str, tolerance: float, max_iterations: int, info: dict
) -> tuple[np.ndarray, np.ndarray]:
    """Centre and matrix of the MVEE of full-rank points ``z``; records in ``info`` how
    it was solved (CVXPY falls back to Khachiyan when it does not reach an optimum)."""
    if solver == "cvxpy":
        c_z, e_z, status = cvxpy_mvee(z)
        info["status"] = status
        if status == "optimal" and np.all(np.isfinite(c_z)) and np.all(np.isfinite(e_z)):
            return c_z, e_z
        info["converged"] = False
        info["solver"] = "khachiyan (cvxpy fallback)"
        res = khachiyan_mvee(z, tolerance, max_iterations)
        return res.center, res.matrix
    res = khachiyan_mvee(z, tolerance, max_iterations)
    info["converged"] = res.converged
    info["iterations"] = res.iterations
    return res.center, res.matrix


def _check_spd(matrix: np.ndarray, center: np.ndarray) -> bool:
    if not (np.all(np.isfinite(matrix)) and np.all(np.isfinite(center))):
        return False
    if not np.array_equal(matrix, matrix.T):
        return False
    try:
        np.linalg.cholesky(matrix)
    except np.linalg.LinAlgError:
        return False
    return True


class MinVolumeEllipsoid:
    """One minimum-volume enclosing ellipsoid per clique, centre collision-free."""

    def __init__(self, params: MinVolumeEllipsoidParams) -> None:
        self.params = params

    def fit(self, ctx, points: np.ndarray, cliques) -> list[Ellipsoid]:
        p = self.params
        pts = np.asarray(points, dtype=float)
        if not np.all(np.isfinite(pts)):
            raise StageError(_STAGE, _NAME, "the sample points contain NaN or infinity")
        out: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        for i, clique in enumerate(cliques):
            idx = np.asarray(clique, dtype=np.intp).ravel()
            if idx.size == 0:
                raise StageError(_STAGE, _NAME, f"clique {i} is empty")
            center, matrix, info = mvee(
                pts[idx],
                solver=p.solver,
                tolerance=p.tolerance,
                max_iterations=p.max_iterations,
                rank_tolerance=p.rank_tolerance,
                degenerate_radius=p.degenerate_radius,
                min_radius=p.min_radius,
            )
            if not info["converged"]:
                what = (
                    f"CVXPY/Clarabel reported {info['status']!r}; used Khachiyan instead"
                    if p.solver == "cvxpy"
                    else f"Khachiyan did not reach tolerance {p.tolerance:g} in "
                    f"{p.max_iterations} iterations; the ellipsoid still contains the clique"
                )
                ctx.warn(_STAGE, f"clique {i} ({idx.size} points): {what}")
            if not _check_spd(matrix, center):
                raise StageError(
                    _STAGE,
                    _NAME,
                    f"clique {i} ({idx.size} points) gave a non-finite or not positive definite ellipsoid",
                )
            out.append((center, matrix, idx))
        if p.recenter and out:
            centres = np.array([c for c, _, _ in out])
            free = np.asarray(ctx.checker.check_points(centres), dtype=bool)
            for i in np.flatnonzero(~free):
                center, matrix, idx = out[i]
                d = pts[idx] - center
                dist = np.einsum("ij,jk,ik->i", d, matrix, d)
                out[i] = (pts[idx[int(np.argmin(dist))]].copy(), matrix, idx)
        return [Ellipsoid(center=c, matrix=e, clique=idx.copy()) for c, e, idx in out]
