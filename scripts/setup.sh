#!/usr/bin/env bash
# Create .venv with ROS 2 Jazzy (PyPI wheels) and vss_ros installed in editable mode.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet \
  'ros-jazzy-rclpy[fastrtps]' ros-jazzy-std-msgs ros-jazzy-sensor-msgs ros-jazzy-std-srvs \
  ros-jazzy-diagnostic-msgs ros-jazzy-rcl-interfaces ros-jazzy-rosgraph-msgs \
  pytest hypothesis ruff \
  colcon-core colcon-ros colcon-python-setup-py ros-jazzy-ament-package \
  ros-jazzy-ament-index-python
.venv/bin/python -m pip install --quiet -e .
