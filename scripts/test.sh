#!/usr/bin/env bash
# Set up and run the tests (what CI runs): lint, then pytest over real DDS on loopback.
# Every kind of test by default; arguments go to pytest (e.g. -m unit: README, Running the tests).
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}
export VENV
bash scripts/setup.sh
bash scripts/firmware_deps.sh
bash scripts/browser_deps.sh
source scripts/env.sh
"$VENV/bin/ruff" check .
"$VENV/bin/python" -m pytest "$@"
