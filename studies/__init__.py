"""Studies around the paper system: an independent reference, step convergence, ambiguities."""
