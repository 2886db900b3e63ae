"""Benchmarks behind ``gcs bench`` (figures in docs/BENCHMARKS.md, never in timed tests)."""
