"""Regenerate the golden files of tests/golden with the project's own generators.

    .venv/bin/python tests/golden/regenerate.py

Golden files pin the output of the generators (procedural motion, BVH writer, simulator): a test
regenerates each one in memory and compares. Run this only after a deliberate change of a
generator, and say why in the commit.
"""

from __future__ import annotations

from pathlib import Path

HERE = Path(__file__).parent

#: name → (builder description); the builders live in tests/golden/golden_builders.py.
if __name__ == "__main__":
    import sys

    sys.path.insert(0, str(HERE))
    from golden_builders import BUILDERS

    for name, build in BUILDERS.items():
        path = HERE / name
        path.write_bytes(build())
        print(f"wrote {path} ({path.stat().st_size} bytes)")
