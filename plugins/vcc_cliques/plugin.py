"""Registers the ``greedy`` clique cover."""

from __future__ import annotations

import vcc_pipeline

from .greedy import GreedyCliqueCover, GreedyCliqueCoverParams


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
    ]
