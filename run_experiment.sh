#!/usr/bin/env bash
# The main job: the report's section 4.3 experiment (X0 -> Xf, Kp = 0.5, Ko = 1) through the
# real ROS 2 node graph, recorded to a rosbag2 (MCAP) bag, then analysed.
#
#   ./run_experiment.sh [--scenario NAME|FILE] [--output-dir DIR] [--settle-time S]
#                       [--no-animation] [--lockstep] [--separate] [--namespace NS]
#
# Steps (the first run also creates .venv/ and builds ur10_ws/, see scripts/env.sh):
#   1. offline reference: the same scenario simulated without ROS (offline_experiment);
#   2. the graph: recorder_node and the loop (sim_node, controller_node, planner_node composed
#      in one process; --separate: a process each) started by ur10_bringup's run_graph.sh,
#      stopped with SIGINT when the motion has settled; --lockstep: deterministic, in sim time;
#      --namespace NS: the whole graph in /NS (several arms on one ROS domain);
#   3. analysis of the bag (analyze_bag): metrics.json, plots, an animation, report.md,
#      the difference to the offline reference, and a verdict per criterion (printed last).
# Output: runs/<timestamp>/ by default (gitignored), or --output-dir / $UR10_OUTPUT_DIR.
set -euo pipefail
cd "$(dirname "$0")"
# shellcheck source=scripts/env.sh
. scripts/env.sh
ur10_env

scenario=report_4_3 out_dir="${UR10_OUTPUT_DIR:-}" graph_args=() analysis_args=() run_args=()
while [ $# -gt 0 ]; do
  case "$1" in
    --scenario) scenario="${2:?--scenario needs a value}"; shift 2 ;;
    --output-dir) out_dir="${2:?--output-dir needs a value}"; shift 2 ;;
    --settle-time) graph_args+=(--settle-time "${2:?--settle-time needs a value}"); shift 2 ;;
    --no-animation) analysis_args+=(--no-animation); shift ;;
    --lockstep|--separate) run_args+=("$1"); shift ;;
    --namespace) run_args+=(--namespace "${2:?--namespace needs a value}"); shift 2 ;;
    -h|--help) sed -n '2,17p' "$0"; exit 0 ;;
    *) echo "run_experiment.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done
out_dir="${out_dir:-runs/$(date +%Y%m%d-%H%M%S)}"
mkdir -p "$out_dir"
out_dir="$(cd "$out_dir" && pwd)"
bringup="$UR10_WS/install/ur10_bringup"
if [ -f "$scenario" ]; then
  scenario_file="$(cd "$(dirname "$scenario")" && pwd)/$(basename "$scenario")"
else
  scenario_file="$bringup/share/ur10_bringup/config/scenarios/$scenario.yaml"
  [ -f "$scenario_file" ] || { echo "run_experiment.sh: no scenario '$scenario'" >&2; exit 2; }
fi

exe() { printf '%s\n' "$UR10_WS/install/$1/lib/$1/$2"; }

echo "== 1/3 offline reference simulation (no ROS)"
"$(exe ur10_bringup offline_experiment)" --scenario "$scenario_file" --output-dir "$out_dir/offline" \
  ${graph_args[@]+"${graph_args[@]}"}

echo "== 2/3 node graph: recorder_node, sim_node, controller_node, planner_node" \
     "${run_args[*]:-(loop composed in one process)}" \
     "(ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-0}, discovery ${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST})"
"$(exe ur10_bringup run_graph.sh)" --scenario "$scenario_file" --output-dir "$out_dir" \
  ${graph_args[@]+"${graph_args[@]}"} ${run_args[@]+"${run_args[@]}"}

echo "== 3/3 analysis of $out_dir/bag"
"$(exe ur10_analysis analyze_bag)" "$out_dir/bag" --output-dir "$out_dir/analysis" \
  --reference-csv "$out_dir/offline/timeseries.csv" ${analysis_args[@]+"${analysis_args[@]}"}

echo
echo "Done. Bag: $out_dir/bag   report: $out_dir/analysis/report.md"
grep '^verdict:' "$out_dir/analysis/verdict.txt"
