"""Benchmarks: commands that measure and print numbers (never asserted in tests)."""
