"""Benchmarks of the MEPaM package: ``python -m agents.benchmark MODE [options]``.

Each mode is a module of this package with ``add_arguments(parser)`` and
``run(args) -> int``, registered in :data:`agents.benchmark.__main__.MODES`.
Shared helpers (tables, CSV, CPU info, timing) are in :mod:`agents.benchmark.report`.
"""
