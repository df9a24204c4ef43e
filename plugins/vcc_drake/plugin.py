"""Registers the Drake backends."""

from __future__ import annotations

import vcc_pipeline


@vcc_pipeline.hookimpl
def vcc_register_backends():
    return []
