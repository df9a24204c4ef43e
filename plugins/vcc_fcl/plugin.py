"""Registers the vcc_fcl backends."""

import vcc_pipeline


@vcc_pipeline.hookimpl
def vcc_register_backends():
    return []
