"""Registers the vcc_oracle backends."""

import vcc_pipeline


@vcc_pipeline.hookimpl
def vcc_register_backends():
    return []
