"""Benchmarks that print measured figures: the NMPC step, the plants, the bridge, the log reader."""
