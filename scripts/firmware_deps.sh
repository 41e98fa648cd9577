#!/usr/bin/env bash
# The AVR toolchain and simavr from Debian's packages (firmware/ and its tests need them).
# Installs only what is missing; needs root (CI runs as root) or sudo.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/apt_deps.sh firmware_deps gcc-avr avr-libc arduino-core-avr arduino-mk simavr \
  libsimavr-dev libelf-dev pkg-config make g++
