"""Checks of the whole: the paper's validation and report, the throughput benchmark."""
