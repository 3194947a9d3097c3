"""Our FMUs: one folder per FMU script, ``shared`` for the model code every FMU bundles."""
