"""Benchmarks callable from the CLI (``imocap bench ...``); each module prints and returns its figures."""
