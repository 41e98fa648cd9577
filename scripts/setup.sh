#!/usr/bin/env bash
# Create .venv with ROS 2 Jazzy (PyPI wheels) and vss_ros installed in editable mode, every
# package at the version pinned in constraints.txt (the set the tests passed with; refreshed
# by scripts/lock.sh). VENV=DIR installs into another venv; CONSTRAINTS= (empty) installs the
# newest versions instead (what scripts/lock.sh does).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
VENV=${VENV:-.venv}
CONSTRAINTS=${CONSTRAINTS-constraints.txt}
pin=()
if [ -n "$CONSTRAINTS" ]; then
  pin=(-c "$CONSTRAINTS")
fi
if [ ! -x "$VENV/bin/python" ]; then
  "$PY" -m venv "$VENV"
fi
"$VENV/bin/python" -m pip install --quiet ${pin[@]+"${pin[@]}"} --upgrade pip
"$VENV/bin/python" -m pip install --quiet ${pin[@]+"${pin[@]}"} \
  'ros-jazzy-rclpy[fastrtps]' ros-jazzy-std-msgs ros-jazzy-sensor-msgs ros-jazzy-std-srvs \
  ros-jazzy-diagnostic-msgs ros-jazzy-rcl-interfaces ros-jazzy-rosgraph-msgs \
  ros-jazzy-lifecycle-msgs ros-jazzy-rcl-lifecycle foxglove-sdk \
  pytest hypothesis ruff selenium websockets 'dask[distributed]' \
  colcon-core colcon-ros colcon-python-setup-py ros-jazzy-ament-package \
  ros-jazzy-ament-index-python
"$VENV/bin/python" -m pip install --quiet ${pin[@]+"${pin[@]}"} -e .
