"""Benchmarks run by ``tandem bench``; each returns a JSON-able report."""
