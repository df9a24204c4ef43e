"""What every clique-cover backend shares: the common parameters and the
truncated-cover loop (paper, Section IV, TruncatedCliqueCover).

A backend supplies one function, "a large clique of the working graph inside these
candidates"; :func:`truncated_cover` calls it repeatedly and removes what each clique
covers:

- ``mode = "partition"`` (the paper, default): the clique's vertices leave the graph,
  so cliques are disjoint;
- ``mode = "overlap"`` (as Drake's ``IrisInConfigurationSpaceFromCliqueCover`` with
  ``partition = false``): only the clique's edges leave the graph, so later cliques may
  share vertices with it (two cliques share at most one vertex, never an edge). A vertex
  left without edges leaves the graph too (it could only repeat itself as a clique of 1).

It stops when the clique found has fewer than ``min_clique_size`` vertices, or after
``max_cliques`` cliques.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.sparse as sp

from vcc_pipeline import param

__all__ = ["CoverParams", "CoverState", "dense_adjacency", "truncated_cover"]


@dataclass(frozen=True)
class CoverParams:
    """Parameters of every clique-cover backend (``greedy``, ``cpsat``)."""

    min_clique_size: int = param(10, "s_min: stop when the largest clique found has fewer vertices", ge=1)
    mode: Literal["partition", "overlap"] = param(
        "partition",
        "partition: remove a clique's vertices (disjoint cliques, as the paper); "
        "overlap: remove only its edges (cliques may share vertices, as Drake)",
    )
    max_cliques: int | None = param(None, "largest number of cliques per iteration (none: no limit)", ge=1)
    hole_aware: bool = param(
        False,
        "keep each clique's convex hull free of non-member samples that do not see "
        "every member (paper, Section VI: such a hull encloses an obstacle)",
    )
    hole_tolerance: float = param(
        1e-9, "hole_aware: a sample counts as inside a hull within this distance", ge=0
    )


def dense_adjacency(graph) -> np.ndarray:
    """A dense symmetric boolean adjacency with an empty diagonal from a scipy sparse
    matrix or an array (an edge given in one direction only counts both ways)."""
    adj = graph.toarray() if sp.issparse(graph) else np.asarray(graph)
    if adj.ndim != 2 or adj.shape[0] != adj.shape[1]:
        raise ValueError(f"adjacency must be square, got shape {adj.shape}")
    adj = adj.astype(bool)
    adj = adj | adj.T
    np.fill_diagonal(adj, False)
    return adj


@dataclass
class CoverState:
    """The working graph of a cover in progress, handed to the clique finder.

    ``adj`` is the original visibility graph (never modified); ``work`` the graph that
    remains (equal to ``adj`` in partition mode, where removal is through
    ``candidates``); ``candidates`` the vertices still in the graph; ``degrees`` each
    vertex's degree in ``work`` restricted to ``candidates``; ``cliques`` the cliques
    found so far.
    """

    adj: np.ndarray
    work: np.ndarray
    candidates: np.ndarray
    degrees: np.ndarray
    mode: str
    cliques: list[np.ndarray]

    def remove(self, clique: np.ndarray) -> None:
        self.cliques.append(clique)
        if self.mode == "partition":
            self.candidates[clique] = False
            self.degrees = self.degrees - np.count_nonzero(self.work[:, clique], axis=1)
        else:
            if self.work is self.adj:
                self.work = self.adj.copy()
            sub = self.work[np.ix_(clique, clique)]
            self.degrees[clique] -= np.count_nonzero(sub, axis=1)
            self.work[np.ix_(clique, clique)] = False
            self.candidates[clique[self.degrees[clique] == 0]] = False


def truncated_cover(
    adj: np.ndarray,
    find_clique: Callable[[CoverState], np.ndarray],
    min_clique_size: int,
    mode: str = "partition",
    max_cliques: int | None = None,
) -> list[np.ndarray]:
    """Repeatedly ``find_clique(state)`` (a clique of ``state.work`` inside
    ``state.candidates``, sorted indices), remove it as ``mode`` says, until one has
    fewer than ``min_clique_size`` vertices or ``max_cliques`` were found."""
    if mode not in ("partition", "overlap"):
        raise ValueError(f"mode must be 'partition' or 'overlap', got {mode!r}")
    k = adj.shape[0]
    state = CoverState(
        adj=adj,
        work=adj,
        candidates=np.ones(k, dtype=bool),
        degrees=np.count_nonzero(adj, axis=1),
        mode=mode,
        cliques=[],
    )
    while state.candidates.sum() >= min_clique_size:
        if max_cliques is not None and len(state.cliques) >= max_cliques:
            break
        clique = np.asarray(find_clique(state), dtype=np.intp)
        if clique.size < min_clique_size:
            break
        state.remove(clique)
    return state.cliques
