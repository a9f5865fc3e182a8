#!/usr/bin/env bash
# The test suite (the README's second command): fast tests plus integration tests.
# Long tests are marked 'slow' and run with: .venv/bin/pytest -m slow
set -euo pipefail
cd "$(dirname "$0")/.."
[ -x .venv/bin/pytest ] || bash scripts/setup.sh
exec .venv/bin/pytest "$@"
