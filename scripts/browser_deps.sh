#!/usr/bin/env bash
# Headless Chromium and its WebDriver from Debian's packages: the report's browser test
# (test/test_report_browser.py) and scripts/report_screenshot.py need them (Selenium comes
# with the venv, scripts/setup.sh). Installs only what is missing; needs root or sudo.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/apt_deps.sh browser_deps chromium chromium-driver
