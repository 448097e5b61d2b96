#!/usr/bin/env bash
# run_graph.sh: start the UR10 node graph for one scenario, without launch (see --help).
#
#   run_graph.sh --scenario NAME|FILE --output-dir DIR [--settle-time S] [--no-record]
#                [--timeout S] [--lockstep] [--separate] [--namespace NS]
#
# The supervisor is ur10_bringup's run_graph (Python, installed beside this script; its
# module docstring, ur10_bringup/run_graph.py, describes what it starts, waits for and
# writes). This wrapper keeps the command that scripts and docs have always used.
exec "$(dirname "$0")/run_graph" "$@"
