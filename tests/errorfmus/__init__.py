"""Test FMUs that fail on purpose, and helpers to build and corrupt FMU archives (tests only)."""
