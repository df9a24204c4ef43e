"""A low-discrepancy sampler plugin for vcc-pipeline."""
