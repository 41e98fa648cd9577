#!/usr/bin/env bash
# Set up and run the tests (what CI runs): lint, then pytest over real DDS on loopback.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/firmware_deps.sh
bash scripts/browser_deps.sh
source scripts/env.sh
.venv/bin/ruff check .
.venv/bin/python -m pytest "$@"
