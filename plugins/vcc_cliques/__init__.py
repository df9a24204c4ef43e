"""vcc_cliques: clique covers of visibility graphs (the ``greedy`` backend)."""

from .greedy import (
    GreedyCliqueCover,
    GreedyCliqueCoverParams,
    dense_adjacency,
    greedy_clique_cover,
    greedy_max_clique,
    multistart_max_clique,
)

__all__ = [
    "GreedyCliqueCover",
    "GreedyCliqueCoverParams",
    "dense_adjacency",
    "greedy_clique_cover",
    "greedy_max_clique",
    "multistart_max_clique",
]
