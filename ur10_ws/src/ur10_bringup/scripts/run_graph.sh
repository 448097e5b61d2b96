#!/usr/bin/env bash
# run_graph.sh: start the UR10 node graph for one scenario, without launch.
#
#   run_graph.sh --scenario NAME|FILE --output-dir DIR [--settle-time S] [--no-record]
#                [--timeout S] [--lockstep] [--separate] [--namespace NS]
#
# Starts recorder_node (unless --no-record) and the loop: by default sim_node, controller_node
# and planner_node composed in one process (ur10_bringup loop_container: one executor, the
# loop's hops by direct calls, every topic still published); with --separate each of them as
# a process of its own, talking over DDS only. Every node gets the scenario's parameter file.
# It waits until the planner has finished its motion (it runs with exit_when_done), lets the
# controller settle for --settle-time seconds (default: the scenario's ur10_scenario
# settle_time; in --lockstep simulated seconds: the planner holds its goal that much longer),
# stops every node with SIGINT, and checks every exit code. Whatever happens (a node dies,
# Ctrl-C, a timeout), every process it started is stopped before it returns: a trap signals
# each node's own process group.
#
# --namespace NS runs the whole graph (recorder included) in namespace /NS, so that several
# graphs share one ROS domain (two arms in one cell): the scenario's node sections are keyed
# to the nodes' full names (/NS/sim_node) in DIR/scenario_ns.yaml, and in --lockstep the sim
# clock is /NS/clock (every node's /clock is remapped), so each graph keeps its own sim time.
#
# Output: DIR/bag (rosbag2, MCAP), DIR/logs/<node>.log, DIR/scenario.yaml (the file used),
# DIR/graph_overrides.yaml (the parameters this script adds), DIR/graph.json (exit codes, CPU
# seconds per process, timing). Exit status 0 only if every node exited 0.
#
# It runs `ros2 run <pkg> <exe>` when `ros2` is on PATH and the installed executable
# (<prefix>/lib/<pkg>/<exe>, which is what `ros2 run` runs) otherwise. The environment must be
# set up (scripts/env.sh of the repository, or a sourced ROS 2 Jazzy install + workspace).
# The caller's ROS_DOMAIN_ID and discovery range when set; else ROS's default domain (0), with
# discovery on this machine only:
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-0}"
set -uo pipefail

log() { printf '[run_graph %6ss] %s\n' "$(elapsed)" "$*" >&2; }
die() { log "error: $*"; exit 2; }
start_ns=$(date +%s%N)
elapsed() { local ms=$(( ($(date +%s%N) - start_ns) / 1000000 )); printf '%d.%d' $((ms / 1000)) $((ms % 1000 / 100)); }

scenario='' out_dir='' settle='' record=1 timeout=300 lockstep=0 composed=1 ns=''
while [ $# -gt 0 ]; do
  case "$1" in
    --scenario) scenario="${2:?--scenario needs a value}"; shift 2 ;;
    --output-dir) out_dir="${2:?--output-dir needs a value}"; shift 2 ;;
    --settle-time) settle="${2:?--settle-time needs a value}"; shift 2 ;;
    --no-record) record=0; shift ;;
    --timeout) timeout="${2:?--timeout needs a value}"; shift 2 ;;
    --lockstep) lockstep=1; shift ;;
    --separate) composed=0; shift ;;
    --namespace) ns="${2:?--namespace needs a value}"; shift 2 ;;
    -h|--help) sed -n '2,30p' "$0"; exit 0 ;;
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
scenario_given="$scenario_file"
node_args=()  # ROS arguments every node gets
if [ -n "$ns" ]; then
  ns="/${ns#/}"; ns="${ns%/}"
  case "$ns" in /|*[!a-zA-Z0-9_/]*) die "--namespace: not a ROS namespace: $ns" ;; esac
  # A params file's 'sim_node:' section applies to the node of that name in the root
  # namespace only: key each node section to the full name.
  python3 - "$scenario_file" "$ns" "$out_dir/scenario_ns.yaml" <<'PY' || die "cannot read $scenario_file"
import sys, yaml
doc, ns = yaml.safe_load(open(sys.argv[1])) or {}, sys.argv[2]
out = {}
for key, section in doc.items():
    name = str(key)
    if name == 'ur10_scenario' or name.startswith('/**') or name.startswith(ns + '/'):
        out[name] = section
    else:
        out[f'{ns}/{name.lstrip("/")}'] = section
yaml.safe_dump(out, open(sys.argv[3], 'w'), sort_keys=False)
PY
  scenario_file="$out_dir/scenario_ns.yaml"
  node_args=(-r "__ns:=$ns")
  # Each lockstep graph steps on a sim clock of its own: /clock is ROS-wide.
  [ "$lockstep" = 1 ] && node_args+=(-r "/clock:=$ns/clock")
fi
key="${ns:+$ns/}"  # the prefix of a node section's key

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

# The loop nodes (sim, controller, planner, or their container) get a higher CPU priority when
# allowed, as a real ros2_control / ur_robot_driver setup would; on a busy 2-core machine this
# keeps every joint state answered. UR10_NICE='' disables it.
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
  case "$exe" in sim_node|controller_node|planner_node|loop_container) [ -n "$loop_nice" ] && prio=(nice -n "$loop_nice") ;; esac
  ${prio[@]+"${prio[@]}"} "${cmd[@]}" --ros-args --params-file "$scenario_file" \
    --params-file "$overrides" ${node_args[@]+"${node_args[@]}"} "$@" \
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

cpu_of_group() {  # cpu_of_group <pgid>: CPU seconds (user + system) of its live processes
  python3 - "$1" <<'PY'
import os, sys
pgid, ticks, total = int(sys.argv[1]), os.sysconf('SC_CLK_TCK'), 0
for pid in os.listdir('/proc'):
    if pid.isdigit():
        try:
            f = open(f'/proc/{pid}/stat').read().rsplit(')', 1)[1].split()
        except OSError:
            continue
        if int(f[2]) == pgid:
            total += int(f[11]) + int(f[12])
print(f'{total / ticks:.2f}')
PY
}

declare -A code_of=() cpu_of=()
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
# The settle time is then simulated time: the planner holds its goal that much longer (its
# hold_time counts on the sim clock) and the nodes are stopped as soon as it exits.
hold=$(python3 -c '
import sys, yaml
doc = yaml.safe_load(open(sys.argv[1])) or {}
sect = {}
for key in ("/**", "planner_node", "/planner_node", sys.argv[2] + "/planner_node"):
    sect.update(((doc.get(key) or {}).get("ros__parameters") or {}))
print(float(sect.get("hold_time", 1.0)))' "$scenario_file" "$ns") || die "cannot read $scenario_file"
overrides="$out_dir/graph_overrides.yaml"
# The planner starts moving once its subscribers are there: the recorder, and with separate
# processes the controller (composed, the controller takes the samples by direct calls).
subscribers=$(( record + 1 - composed ))
{
  echo '# Written by run_graph.sh: parameters it adds to the scenario file (applied after it).'
  printf '%s\n' "${key}planner_node:" '  ros__parameters:' '    exit_when_done: true' \
    "    wait_for_subscribers: $subscribers"
  if [ "$lockstep" = 1 ]; then
    printf '%s\n' "    hold_time: $(python3 -c "print($hold + $settle)")" \
      '    use_sim_time: true' '    lockstep: true' \
      "${key}controller_node:" '  ros__parameters:' '    use_sim_time: true' '    lockstep: true' \
      "${key}sim_node:" '  ros__parameters:' '    lockstep: true'
  fi
} > "$overrides"
extra=()
[ "$lockstep" = 1 ] && extra=(-p use_sim_time:=true)
log "ROS_DOMAIN_ID=$ROS_DOMAIN_ID, discovery $ROS_AUTOMATIC_DISCOVERY_RANGE; to watch from another" \
    "terminal: ROS_DOMAIN_ID=$ROS_DOMAIN_ID ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE" \
    "ros2 topic echo ${ns}/joint_states"

if [ "$record" = 1 ]; then
  # A deep queue: in --lockstep the loop runs flat out and the recorder may lag seconds behind.
  start_node ur10_analysis recorder_node -p "output_dir:=$out_dir/bag" -p queue_depth:=20000 \
    ${extra[@]+"${extra[@]}"}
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
# hears the sim (and the controller) before the planner starts, and let the planner wait for
# its subscribers (the controller, and the recorder) before it moves.
if [ "$composed" = 1 ]; then
  start_node ur10_bringup loop_container
  planner=loop_container
  wait_recorded joint_states
else
  start_node ur10_sim sim_node
  wait_recorded joint_states
  start_node ur10_controller controller_node
  wait_recorded commands
  start_node ur10_planner planner_node
  planner=planner_node
fi
# The planner is done when its process exits, or (composed) when its node is destroyed.
planner_done() {
  if [ "$composed" = 1 ]; then
    grep -q '\[\([a-zA-Z0-9_]*\.\)*planner_node\]: finished' "$out_dir/logs/loop_container.log" 2>/dev/null
  else
    ! alive "${pid_of[planner_node]}"
  fi
}

# Wait for the planner to finish, watching every node.
deadline=$(( $(date +%s) + timeout ))
last_report=0
while ! planner_done; do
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
    line=$(grep '\[\([a-zA-Z0-9_]*\.\)*planner_node\]' "$out_dir/logs/$planner.log" 2>/dev/null | tail -n 1 | cut -c1-110)
    log "planner running: ${line:-starting}"
  fi
  sleep 0.2
done
if [ "$composed" = 0 ]; then
  reap planner_node
  log "planner_node finished (code ${code_of[planner_node]})"
else
  log 'planner_node finished'
fi
wall_settle=$settle
if [ "$lockstep" = 1 ]; then
  log "settled for ${settle} s of sim time (the planner's hold)"
  wall_settle=0
else
  log "settling for ${settle} s"
fi
settle_end=$(( $(date +%s%N) + ${wall_settle%.*} * 1000000000 ))
while [ "$(date +%s%N)" -lt "$settle_end" ]; do
  for exe in "${order[@]}"; do
    [ "$exe" = planner_node ] && continue
    alive "${pid_of[$exe]}" || { reap "$exe"; log "error: $exe exited during settling (code ${code_of[$exe]})"; exit 1; }
  done
  sleep 0.2
done

# Stop: the controller first (the sim then stops on its command timeout), the recorder last.
# Each process's CPU time is read just before it is stopped.
for exe in controller_node sim_node loop_container recorder_node; do
  [ -n "${pid_of[$exe]:-}" ] || continue
  cpu_of[$exe]=$(cpu_of_group "${pid_of[$exe]}")
  stop_node "$exe"; reap "$exe"
  log "stopped $exe (exit code ${code_of[$exe]}, ${cpu_of[$exe]} s of CPU)"
done
trap - EXIT INT TERM

status=0
json='{' cpu='{'
for exe in "${order[@]}"; do
  [ "${code_of[$exe]}" = 0 ] || { status=1; log "error: $exe exited with code ${code_of[$exe]}"; }
  json+="\"$exe\": ${code_of[$exe]}, "
  [ -n "${cpu_of[$exe]:-}" ] && cpu+="\"$exe\": ${cpu_of[$exe]}, "
done
json="${json%, }}" cpu="${cpu%, }}"
mode=$([ "$composed" = 1 ] && echo composed || echo separate)
printf '{"exit_codes": %s, "cpu_s": %s, "mode": "%s", "lockstep": %s, "scenario": "%s", "namespace": "%s", "settle_time_s": %s, "ros_domain_id": %s, "elapsed_s": %s}\n' \
  "$json" "$cpu" "$mode" "$([ "$lockstep" = 1 ] && echo true || echo false)" "$scenario_given" "$ns" \
  "$settle" "$ROS_DOMAIN_ID" "$(elapsed)" > "$out_dir/graph.json"
[ "$status" = 0 ] && log "all nodes exited cleanly; output in $out_dir"
exit "$status"
