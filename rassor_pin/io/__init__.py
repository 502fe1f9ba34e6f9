"""Files: the measured-log CSV format and a run's result files."""
