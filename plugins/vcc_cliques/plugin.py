"""Registers the ``greedy``, ``cpsat`` and ``singletons`` clique covers."""

from __future__ import annotations

import vcc_pipeline

from .cpsat import CpsatCliqueCover, CpsatCliqueCoverParams
from .greedy import GreedyCliqueCover, GreedyCliqueCoverParams
from .singletons import SingletonCliqueCover, SingletonCliqueCoverParams


@vcc_pipeline.hookimpl
def vcc_register_backends():
    return [
        vcc_pipeline.Backend(
            stage="clique_cover",
            name="greedy",
            factory=GreedyCliqueCover,
            params=GreedyCliqueCoverParams,
            description=(
                "repeated greedy maximum clique (highest degree inside the candidate "
                "set, best of several spread-out starts), each clique removed, until one "
                "is smaller than min_clique_size"
            ),
        ),
        vcc_pipeline.Backend(
            stage="clique_cover",
            name="cpsat",
            factory=CpsatCliqueCover,
            params=CpsatCliqueCoverParams,
            needs=("ortools",),
            extra="cpsat",
            description=(
                "repeated exact maximum clique (OR-Tools CP-SAT on the paper's integer "
                "program with clique inequalities of the complement, greedy warm start, "
                "time limit per clique with the gap reported)"
            ),
        ),
        vcc_pipeline.Backend(
            stage="clique_cover",
            name="singletons",
            factory=SingletonCliqueCover,
            params=SingletonCliqueCoverParams,
            description=(
                "every sample its own one-point 'clique' (the graph is ignored): the "
                "seeding of the paper's IOS baseline, one seed per sample"
            ),
        ),
    ]
