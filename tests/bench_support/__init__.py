"""FMUs for the benchmark (python -m cosim.bench): a no-op FMU (pythonfmu and C) and a small lag."""
