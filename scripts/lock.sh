#!/usr/bin/env bash
# Refresh constraints.txt: a fresh venv in a temp dir gets scripts/setup.sh's requirements
# unpinned (the newest versions that resolve), then its freeze is written to constraints.txt.
# Run scripts/test.sh on the new pins before committing them; git diff constraints.txt shows
# what moved.
set -euo pipefail
cd "$(dirname "$0")/.."
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
VENV="$tmp/venv" CONSTRAINTS='' bash scripts/setup.sh
{
  echo "# Every package of the test venv at the version the tests passed with: scripts/setup.sh"
  echo "# installs with -c constraints.txt; scripts/lock.sh rewrites this file from a fresh venv"
  echo "# (pip freeze --all --exclude-editable). The underscore names (rclpy, std_msgs, ...) are"
  echo "# metadata that the ros-* wheels ship inside them, not separate installs."
  "$tmp/venv/bin/python" -m pip freeze --all --exclude-editable
} > "$tmp/constraints.txt"
mv "$tmp/constraints.txt" constraints.txt
echo "lock: constraints.txt: $(grep -vc '^#' constraints.txt) packages"
