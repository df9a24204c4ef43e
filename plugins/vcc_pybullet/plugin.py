"""Registers the vcc_pybullet backends."""

import vcc_pipeline


@vcc_pipeline.hookimpl
def vcc_register_backends():
    return []
