#!/usr/bin/env bash
# The whole test suite: lint (ruff), types (mypy --strict, every module), then pytest over every
# package's test/ folder (unit tests, real rclpy nodes over DDS on loopback, real bags).
# Sets up .venv and builds the workspace on first use (see scripts/env.sh).
#   ./run_tests.sh            everything (and the 15 slowest tests of the node and graph tiers)
#   ./run_tests.sh --fast     lint, types and the tests that need no ROS 2 graph (pytest -m
#                             unit, on every core; the tiers are set in ur10_ws/src/conftest.py)
#   ./run_tests.sh ARGS...    pytest ARGS (e.g. -m node, -k replace, a test file)
set -euo pipefail
cd "$(dirname "$0")"
# shellcheck source=scripts/env.sh
. scripts/env.sh
ur10_env
# Tests that start ROS processes pick domains of their own; anything else runs on one of this
# run's (101..200 by PID), never on a domain a user's graph may be using.
export ROS_DOMAIN_ID="${UR10_TEST_DOMAIN_ID:-$(( 101 + $$ % 100 ))}"

echo '== ruff'
ruff check ur10_ws/src scripts
echo '== mypy'
mypy --config-file mypy.ini
echo '== pytest'
# The unit tier starts no ROS process and shares no domain, clock or file: it runs on every
# core (pytest-xdist). The node and graph tiers measure real time, so they run one at a time.
if [ "${1:-}" = --fast ]; then
  shift
  exec python -m pytest -m unit -n auto "$@"
fi
if [ $# -eq 0 ]; then
  rc=0
  python -m pytest -m unit -n auto || rc=$?
  echo '== pytest (node and graph tiers, one test at a time)'
  python -m pytest -m 'not unit' --durations=15 || rc=$?
  exit "$rc"
fi
exec python -m pytest "$@"
