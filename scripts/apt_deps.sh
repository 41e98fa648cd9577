#!/usr/bin/env bash
# Install the Debian packages of the list that are missing: apt_deps.sh WHO PKG [PKG ...]
# (WHO names the caller in the messages). Needs root (CI runs as root) or sudo.
set -euo pipefail
who=$1
shift
missing=""
for p in "$@"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
if [ -z "$missing" ]; then
  exit 0
fi
echo "$who: installing$missing"
SUDO=""
if [ "$(id -u)" != "0" ]; then
  command -v sudo >/dev/null || { echo "$who: need root to install$missing" >&2; exit 1; }
  SUDO=sudo
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq $missing > /dev/null
