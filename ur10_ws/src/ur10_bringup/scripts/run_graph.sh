#!/usr/bin/env bash
# run_graph.sh: start the UR10 node graph for one scenario, without launch.
#
#   run_graph.sh --scenario NAME|FILE --output-dir DIR [--settle-time S] [--no-record]
#                [--timeout S] [--lockstep]
#
# Starts recorder_node (unless --no-record), sim_node, controller_node and planner_node as
# processes, each with the scenario's parameter file, waits until the planner has finished its
# motion (it runs with exit_when_done), lets the controller settle for --settle-time seconds
# (default: the scenario's ur10_scenario settle_time), stops every node with SIGINT, and checks
# every exit code. Whatever happens (a node dies, Ctrl-C, a timeout), every process it started
# is stopped before it returns: a trap signals each node's own process group.
#
# Output: DIR/bag (rosbag2, MCAP), DIR/logs/<node>.log, DIR/scenario.yaml (the file used),
# DIR/graph.json (exit codes, timing). Exit status 0 only if every node exited 0.
#
# It runs `ros2 run <pkg> <exe>` when `ros2` is on PATH and the installed executable
# (<prefix>/lib/<pkg>/<exe>, which is what `ros2 run` runs) otherwise. The environment must be
# set up (scripts/env.sh of the repository, or a sourced ROS 2 Jazzy install + workspace).
# DDS discovery stays on this machine unless the caller sets otherwise:
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( 101 + $$ % 100 ))}"
set -uo pipefail

log() { printf '[run_graph %6ss] %s\n' "$(elapsed)" "$*" >&2; }
die() { log "error: $*"; exit 2; }
start_ns=$(date +%s%N)
elapsed() { local ms=$(( ($(date +%s%N) - start_ns) / 1000000 )); printf '%d.%d' $((ms / 1000)) $((ms % 1000 / 100)); }

scenario='' out_dir='' settle='' record=1 timeout=300 lockstep=0
while [ $# -gt 0 ]; do
  case "$1" in
    --scenario) scenario="${2:?--scenario needs a value}"; shift 2 ;;
    --output-dir) out_dir="${2:?--output-dir needs a value}"; shift 2 ;;
    --settle-time) settle="${2:?--settle-time needs a value}"; shift 2 ;;
    --no-record) record=0; shift ;;
    --timeout) timeout="${2:?--timeout needs a value}"; shift 2 ;;
    --lockstep) lockstep=1; shift ;;
    -h|--help) sed -n '2,24p' "$0"; exit 0 ;;
    *) die "unknown argument $1 (see --help)" ;;
  esac
done
[ -n "$scenario" ] || die '--scenario is required'
[ -n "$out_dir" ] || die '--output-dir is required'
command -v python3 >/dev/null || die 'python3 not found'

find_share() {  # find_share <pkg> <relative path>: first match on AMENT_PREFIX_PATH
  local IFS=:
  for prefix in ${AMENT_PREFIX_PATH:-}; do
    if [ -e "$prefix/share/$1/$2" ]; then printf '%s\n' "$prefix/share/$1/$2"; return 0; fi
  done
  return 1
}

if [ -f "$scenario" ]; then
  scenario_file="$scenario"
else
  scenario_file="$(find_share ur10_bringup "config/scenarios/$scenario.yaml")" \
    || die "no scenario '$scenario' (neither a file nor share/ur10_bringup/config/scenarios/$scenario.yaml)"
fi
if [ -z "$settle" ]; then
  settle=$(python3 -c '
import sys, yaml
doc = yaml.safe_load(open(sys.argv[1])) or {}
meta = (doc.get("ur10_scenario") or {}).get("ros__parameters") or {}
print(float(meta.get("settle_time", 10.0)))' "$scenario_file") \
    || die "cannot read $scenario_file"
fi

mkdir -p "$out_dir/logs" || die "cannot create $out_dir"
[ -e "$out_dir/bag" ] && die "$out_dir/bag exists already: choose a new --output-dir"
cp "$scenario_file" "$out_dir/scenario.yaml"

declare -A pid_of=()  # node -> PID (= its process group id, thanks to set -m)
order=()
set -m  # each background job gets its own process group and keeps SIGINT

executable() {  # executable <pkg> <exe>: the command line that runs it
  if command -v ros2 >/dev/null 2>&1; then
    printf 'ros2\nrun\n%s\n%s\n' "$1" "$2"; return 0
  fi
  local IFS=:
  for prefix in ${AMENT_PREFIX_PATH:-}; do
    if [ -x "$prefix/lib/$1/$2" ]; then printf '%s\n' "$prefix/lib/$1/$2"; return 0; fi
  done
  return 1
}

# The loop nodes (sim, controller, planner) get a higher CPU priority when allowed, as a real
# ros2_control / ur_robot_driver setup would; on a busy 2-core machine this keeps every joint
# state answered. UR10_NICE='' disables it.
# In lockstep nothing is real time and the loop runs flat out: no priority, so that the
# recorder keeps up.
loop_nice="${UR10_NICE--10}"
[ "$lockstep" = 1 ] && loop_nice=''

if [ -n "$loop_nice" ] && ! nice -n "$loop_nice" true 2>/dev/null; then loop_nice=''; fi
if [ -n "$loop_nice" ] && [ "$(nice -n "$loop_nice" nice)" -ge "$(nice)" ]; then loop_nice=''; fi

start_node() {  # start_node <pkg> <exe> [extra ros args...]
  local pkg="$1" exe="$2"; shift 2
  local -a cmd prio=()
  mapfile -t cmd < <(executable "$pkg" "$exe") || true
  [ ${#cmd[@]} -gt 0 ] || die "executable $pkg/$exe not found (is the workspace built and sourced?)"
  case "$exe" in sim_node|controller_node|planner_node) [ -n "$loop_nice" ] && prio=(nice -n "$loop_nice") ;; esac
  ${prio[@]+"${prio[@]}"} "${cmd[@]}" --ros-args --params-file "$scenario_file" "$@" \
    >"$out_dir/logs/$exe.log" 2>&1 &
  pid_of[$exe]=$!
  order+=("$exe")
  log "started $exe (pid ${pid_of[$exe]})"
}

alive() { kill -0 "$1" 2>/dev/null; }

stop_node() {  # stop_node <exe>: SIGINT to its group, SIGTERM after 10 s, SIGKILL after 15 s
  local exe="$1" pid="${pid_of[$1]:-}" i
  [ -n "$pid" ] || return 0
  alive "$pid" || return 0
  kill -INT -- "-$pid" 2>/dev/null
  for i in $(seq 100); do alive "$pid" || return 0; sleep 0.1; done
  log "warning: $exe ignored SIGINT for 10 s; sending SIGTERM"
  kill -TERM -- "-$pid" 2>/dev/null
  for i in $(seq 50); do alive "$pid" || return 0; sleep 0.1; done
  log "warning: $exe ignored SIGTERM; sending SIGKILL"
  kill -KILL -- "-$pid" 2>/dev/null
}

declare -A code_of=()
reap() {  # reap <exe>: wait for it and store its exit code
  local exe="$1"
  [ -n "${code_of[$exe]:-}" ] && return 0
  wait "${pid_of[$exe]}" 2>/dev/null
  code_of[$exe]=$?
}

cleanup() {
  local exe
  for exe in "${order[@]}"; do stop_node "$exe"; done
  for exe in "${order[@]}"; do reap "$exe"; done
}
on_signal() { log "interrupted: stopping every node"; cleanup; exit 130; }
trap on_signal INT TERM
trap cleanup EXIT

# --lockstep: sim_node publishes /clock and steps only when the command answering its last
# joint state has arrived; every other node runs on that clock and answers in order, so a run
# is reproducible and equals the offline simulation (and goes as fast as the CPU allows).
extra=() sim_extra=()
if [ "$lockstep" = 1 ]; then
  extra=(-p use_sim_time:=true -p lockstep:=true)
  sim_extra=(-p lockstep:=true)
fi

if [ "$record" = 1 ]; then
  # A deep queue: in --lockstep the loop runs flat out and the recorder may lag seconds behind.
  start_node ur10_analysis recorder_node -p "output_dir:=$out_dir/bag" -p queue_depth:=20000 \
    ${extra[@]+-p use_sim_time:=true}
  # The recorder prints 'recording' once its subscriptions exist: start nothing before.
  for i in $(seq 150); do
    grep -q 'recording' "$out_dir/logs/recorder_node.log" 2>/dev/null && break
    alive "${pid_of[recorder_node]}" || { cat "$out_dir/logs/recorder_node.log" >&2; die 'recorder_node exited at start'; }
    sleep 0.1
  done
fi
wait_recorded() {  # wait_recorded <topic>: until the recorder has its first message
  [ "$record" = 1 ] || return 0
  local i
  for i in $(seq 200); do
    grep -q "first message on .*$1\$" "$out_dir/logs/recorder_node.log" 2>/dev/null && return 0
    sleep 0.05
  done
  log "warning: the recorder got no $1 within 10 s; the bag may miss the start"
}

# DDS discovery among processes started together can take seconds: make sure the recorder
# hears the sim and the controller before the planner starts, and let the planner wait for
# its subscribers (the controller, and the recorder) before it moves.
start_node ur10_kinematics sim_node ${sim_extra[@]+"${sim_extra[@]}"}
wait_recorded joint_states
start_node ur10_controller controller_node ${extra[@]+"${extra[@]}"}
wait_recorded commands
start_node ur10_planner planner_node -p exit_when_done:=true \
  -p wait_for_subscribers:=$(( 1 + record )) ${extra[@]+"${extra[@]}"}

# Wait for the planner to finish, watching every node.
deadline=$(( $(date +%s) + timeout ))
last_report=0
while alive "${pid_of[planner_node]}"; do
  for exe in "${order[@]}"; do
    if [ "$exe" != planner_node ] && ! alive "${pid_of[$exe]}"; then
      reap "$exe"
      log "error: $exe exited early (code ${code_of[$exe]}); last log lines:"
      tail -n 15 "$out_dir/logs/$exe.log" >&2
      exit 1
    fi
  done
  if [ "$(date +%s)" -ge "$deadline" ]; then
    log "error: planner_node still running after ${timeout} s"; exit 1
  fi
  now=$(date +%s)
  if [ $(( now - last_report )) -ge 2 ]; then
    last_report=$now
    line=$(grep -v '^\s*$' "$out_dir/logs/planner_node.log" 2>/dev/null | tail -n 1 | cut -c1-110)
    log "planner running: ${line:-starting}"
  fi
  sleep 0.2
done
reap planner_node
log "planner_node finished (code ${code_of[planner_node]}); settling for ${settle} s"
settle_end=$(( $(date +%s%N) + ${settle%.*} * 1000000000 ))
while [ "$(date +%s%N)" -lt "$settle_end" ]; do
  for exe in "${order[@]}"; do
    [ "$exe" = planner_node ] && continue
    alive "${pid_of[$exe]}" || { reap "$exe"; log "error: $exe exited during settling (code ${code_of[$exe]})"; exit 1; }
  done
  sleep 0.2
done

# Stop: the controller first (the sim then stops on its command timeout), the recorder last.
for exe in controller_node sim_node recorder_node; do
  [ -n "${pid_of[$exe]:-}" ] || continue
  stop_node "$exe"; reap "$exe"
  log "stopped $exe (exit code ${code_of[$exe]})"
done
trap - EXIT INT TERM

status=0
json='{'
for exe in "${order[@]}"; do
  [ "${code_of[$exe]}" = 0 ] || { status=1; log "error: $exe exited with code ${code_of[$exe]}"; }
  json+="\"$exe\": ${code_of[$exe]}, "
done
json="${json%, }}"
printf '{"exit_codes": %s, "scenario": "%s", "settle_time_s": %s, "ros_domain_id": %s, "elapsed_s": %s}\n' \
  "$json" "$scenario_file" "$settle" "$ROS_DOMAIN_ID" "$(elapsed)" > "$out_dir/graph.json"
[ "$status" = 0 ] && log "all nodes exited cleanly; output in $out_dir"
exit "$status"
