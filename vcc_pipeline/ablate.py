"""``vcc ablate``: run every variant x seed of a study and compare them."""

from __future__ import annotations

from .errors import InputError


def main(args) -> int:
    raise InputError("vcc ablate is not implemented yet")
