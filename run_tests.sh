#!/usr/bin/env bash
# The whole test suite: lint (ruff), types (mypy on the ROS-free cores), then pytest over every
# package's test/ folder (unit tests, real rclpy nodes over DDS on loopback, real bags).
# Sets up .venv and builds the workspace on first use (see scripts/env.sh).
set -euo pipefail
cd "$(dirname "$0")"
# shellcheck source=scripts/env.sh
. scripts/env.sh
ur10_env

echo '== ruff'
ruff check ur10_ws/src scripts
echo '== mypy (cores)'
mypy --config-file mypy.ini
echo '== pytest'
exec python -m pytest "$@"
