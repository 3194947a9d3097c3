"""Test support: small FMUs with known answers for the co-simulation master tests."""
