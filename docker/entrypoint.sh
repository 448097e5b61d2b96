#!/usr/bin/env bash
# Entry point of the UR10 image: sources ROS 2 Jazzy and the built workspace, then runs the
# command (default: ./run_experiment.sh, the main job) with its output in a new folder under
# the mounted /out, and gives the files written there to the owner of /out.
#
#   docker run --rm --network none -v "$PWD/runs:/out" ur10_ws:jazzy [COMMAND ARGS...]
#
# Output: /out/<date-time>/ unless UR10_OUTPUT_DIR or --output-dir says otherwise (a fixed
# folder would make the second run fail: run_graph.sh refuses to overwrite a bag).
# SIGINT / SIGTERM (Ctrl-C, docker stop) are passed on to the command's process group, so
# run_graph.sh stops every node cleanly and the bag stays valid.

ros_setup="${UR10_ROS_SETUP:-/opt/ros/${ROS_DISTRO:-jazzy}/setup.bash}"
ur10_home="${UR10_HOME:-/ur10}"
out_root="${UR10_OUTPUT_ROOT:-/out}"

# The ROS setup scripts read unset variables: no `set -u` before sourcing them.
if [ -f "$ros_setup" ]; then
  # shellcheck disable=SC1090
  . "$ros_setup"
fi
if [ -f "$ur10_home/ur10_ws/install/setup.bash" ]; then
  # shellcheck disable=SC1091
  . "$ur10_home/ur10_ws/install/setup.bash"
fi
cd "$ur10_home" || { echo "ur10-entrypoint: no workspace at $ur10_home" >&2; exit 1; }
[ $# -gt 0 ] || set -- ./run_experiment.sh

case " $* " in
  *' --output-dir '*) ;;
  *) if [ -z "${UR10_OUTPUT_DIR:-}" ] && [ -d "$out_root" ]; then
       UR10_OUTPUT_DIR="$out_root/$(date +%Y%m%d-%H%M%S)"
       export UR10_OUTPUT_DIR
     fi ;;
esac
[ -n "${UR10_OUTPUT_DIR:-}" ] && echo "ur10-entrypoint: output goes to $UR10_OUTPUT_DIR" \
  "(host: the folder mounted on $out_root)"

# The command runs in a process group of its own (set -m; it also keeps SIGINT, which a
# non-interactive shell would ignore in a background job); the traps forward the signals.
set -m
"$@" &
child=$!
trap 'kill -INT -- "-$child" 2>/dev/null' INT
trap 'kill -TERM -- "-$child" 2>/dev/null' TERM
code=0
while :; do
  wait "$child"
  code=$?
  # wait returns > 128 when a trapped signal interrupted it; the child may still run.
  kill -0 "$child" 2>/dev/null || break
done

# Files written as root in a bind mount would belong to root on the host.
if [ "$(id -u)" = 0 ] && [ -d "$out_root" ] && [ "$(stat -c %u "$out_root")" != 0 ]; then
  find "$out_root" -uid 0 -exec chown --no-dereference --reference="$out_root" {} + \
    2>/dev/null || true
fi
exit "$code"
