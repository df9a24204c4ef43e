"""vcc_cliques: clique covers of visibility graphs (``greedy`` and ``cpsat``)."""

from .cover import CoverParams, CoverState, dense_adjacency, truncated_cover
from .cpsat import (
    CpsatCliqueCover,
    CpsatCliqueCoverParams,
    MaxCliqueResult,
    complement_clique_cover,
    core_vertices,
    cpsat_clique_cover,
    cpsat_max_clique,
    degeneracy_order,
)
from .greedy import (
    GreedyCliqueCover,
    GreedyCliqueCoverParams,
    greedy_clique_cover,
    greedy_max_clique,
    hole_free_clique,
    multistart_cliques,
    multistart_max_clique,
)
from .holes import Witness, hull_witnesses, in_hull_support, repair_clique

__all__ = [
    "CoverParams",
    "CoverState",
    "CpsatCliqueCover",
    "CpsatCliqueCoverParams",
    "GreedyCliqueCover",
    "GreedyCliqueCoverParams",
    "MaxCliqueResult",
    "Witness",
    "complement_clique_cover",
    "core_vertices",
    "cpsat_clique_cover",
    "cpsat_max_clique",
    "degeneracy_order",
    "dense_adjacency",
    "greedy_clique_cover",
    "greedy_max_clique",
    "hole_free_clique",
    "hull_witnesses",
    "in_hull_support",
    "multistart_cliques",
    "multistart_max_clique",
    "repair_clique",
    "truncated_cover",
]
