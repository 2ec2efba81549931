"""What a run writes: the record of the flight, its metrics, plots and the run directory."""
