"""Measured comparisons (not tests). Each module ``bench_<name>.py`` provides ``register(subparsers)``
and is run as ``zerotilt bench <name>``; results print as a table with the baseline beside them and
optionally as JSON (``--json FILE``; keys documented in benchmarks/README.md)."""
