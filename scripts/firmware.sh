#!/usr/bin/env bash
# Build the firmware for the Mega 2560 (prints flash and RAM use), run its host unit tests,
# build the simavr harness. Installs the toolchain first if it is missing.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/firmware_deps.sh
make -s -C firmware 2>&1 | grep -E '^(flash|Program|Data)' || true
test -f firmware/build-mega2560/firmware.elf
make -s -C firmware host-test
make -s -C firmware sim
