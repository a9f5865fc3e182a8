"""Benchmarks callable from the CLI (``imocap bench ...``); each module prints and returns its figures.

Each runs in one process on this package alone; a benchmark that needs a router, service processes or
``services/`` is a script in bench/ (README, Layout).
"""
