#!/usr/bin/env bash
# Headless Chromium and its WebDriver from Debian's packages, and Selenium in the venv: the
# report's browser test (test/test_report_browser.py) and scripts/report_screenshot.py need
# them. Installs only what is missing; apt needs root (CI runs as root) or sudo.
# Usage: browser_deps.sh [PYTHON]   (the venv's python; default .venv/bin/python)
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${1:-.venv/bin/python}
PKGS="chromium chromium-driver"
missing=""
for p in $PKGS; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
if [ -n "$missing" ]; then
  echo "browser_deps: installing$missing"
  SUDO=""
  if [ "$(id -u)" != "0" ]; then
    command -v sudo >/dev/null || { echo "browser_deps: need root to install$missing" >&2; exit 1; }
    SUDO=sudo
  fi
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq $missing > /dev/null
fi
if ! "$PY" -c 'import selenium' 2>/dev/null; then
  echo "browser_deps: installing selenium into $("$PY" -c 'import sys; print(sys.prefix)')"
  "$PY" -m pip install --quiet selenium
fi
