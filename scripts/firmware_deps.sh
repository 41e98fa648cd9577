#!/usr/bin/env bash
# The AVR toolchain and simavr from Debian's packages (firmware/ and its tests need them).
# Installs only what is missing; needs root (CI runs as root) or sudo.
set -euo pipefail
PKGS="gcc-avr avr-libc arduino-core-avr arduino-mk simavr libsimavr-dev libelf-dev pkg-config make g++"
missing=""
for p in $PKGS; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
if [ -z "$missing" ]; then
  exit 0
fi
echo "firmware_deps: installing$missing"
SUDO=""
if [ "$(id -u)" != "0" ]; then
  command -v sudo >/dev/null || { echo "firmware_deps: need root to install$missing" >&2; exit 1; }
  SUDO=sudo
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq $missing > /dev/null
