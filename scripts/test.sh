#!/usr/bin/env bash
# The test suite (the README's second command): fast tests plus integration tests.
# Long tests are marked 'slow' and run with: .venv/bin/pytest -m slow
# Two workers (pytest-xdist), a test file each at a time: most integration tests wait on real-time streams
# and process start-ups, so two files at once take about half the time on 2 cores (docs/benchmarks.md, "Test
# suite time"). IMOCAP_TEST_WORKERS=0 runs them in this process, one after the other.
set -euo pipefail
cd "$(dirname "$0")/.."
[ -x .venv/bin/pytest ] || bash scripts/setup.sh
exec .venv/bin/pytest -n "${IMOCAP_TEST_WORKERS:-2}" --dist loadfile "$@"
