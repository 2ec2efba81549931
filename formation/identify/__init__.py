"""Identification of the NMPC's first-order model: from JSBSim step responses, or from a log."""
