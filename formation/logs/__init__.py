"""Tools on flight logs: report, playback, re-simulation, and the flight series they read."""
