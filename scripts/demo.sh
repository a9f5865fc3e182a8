#!/usr/bin/env bash
# The README's first command: set up the environment (once) and run the live demo.
# Extra arguments go to `imocap demo` (e.g. --seconds 30). Ctrl-C stops every process.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec .venv/bin/imocap demo "$@"
