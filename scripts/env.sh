# shellcheck shell=bash
# Source this file: it sets up (first time) and activates the project's environment.
#
#   1. a virtual environment at <repo>/.venv with the pinned requirements.txt (ROS 2 Jazzy
#      rclpy + Fast DDS + common_interfaces as wheels, numpy, rosbags, colcon, test tools);
#      on a machine with /opt/ros/jazzy sourced (ROS_DISTRO=jazzy) no venv is made unless
#      UR10_USE_VENV=1: the system ROS is used as it is;
#   2. `colcon build` of ur10_ws/ into ur10_ws/install/ when a source file changed;
#   3. the environment every process of this project needs: loopback-only DDS discovery and a
#      domain id of its own (both overridable), a writable ROS log directory, the install
#      space on AMENT_PREFIX_PATH, PYTHONPATH and (for ur10_msgs' libraries) LD_LIBRARY_PATH.
# Progress goes to stderr; a failing step returns non-zero with the log's path.

UR10_REPO_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export UR10_REPO_ROOT
UR10_VENV="${UR10_VENV:-$UR10_REPO_ROOT/.venv}"
UR10_WS="$UR10_REPO_ROOT/ur10_ws"

_ur10_log() { printf '[ur10] %s\n' "$*" >&2; }

_ur10_python() {
  # The interpreter for the venv: UR10_PYTHON, else python3 if it is >= 3.10.
  local py="${UR10_PYTHON:-python3}"
  if ! "$py" -c 'import sys; sys.exit(0 if sys.version_info >= (3, 10) else 1)' 2>/dev/null; then
    _ur10_log "error: $py is missing or older than Python 3.10; set UR10_PYTHON to a newer one"
    return 1
  fi
  printf '%s\n' "$py"
}

_ur10_setup_venv() {
  local stamp="$UR10_VENV/.ur10-requirements.sha256"
  local want
  want="$(sha256sum "$UR10_REPO_ROOT/requirements.txt" | cut -d' ' -f1)"
  if [ -x "$UR10_VENV/bin/python" ] && [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
    return 0
  fi
  local py log="$UR10_REPO_ROOT/.venv-setup.log"
  py="$(_ur10_python)" || return 1
  _ur10_log "setting up $UR10_VENV (first run: about a minute; log: $log)"
  if ! { "$py" -m venv "$UR10_VENV" \
        && "$UR10_VENV/bin/python" -m pip install --disable-pip-version-check -q \
             -r "$UR10_REPO_ROOT/requirements.txt"; } >"$log" 2>&1; then
    _ur10_log "error: could not install the requirements; see $log"
    tail -n 20 "$log" >&2
    return 1
  fi
  printf '%s\n' "$want" > "$stamp"
}

_ur10_build() {
  local stamp="$UR10_WS/install/.ur10-source.sha256"
  local want
  want="$(cd "$UR10_WS" && find src -type f ! -name '*.pyc' ! -path '*/__pycache__/*' \
          -print0 | sort -z | xargs -0 sha256sum | sha256sum | cut -d' ' -f1)"
  if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
    return 0
  fi
  local log="$UR10_WS/colcon-build.log"
  _ur10_log "building ur10_ws with colcon (log: $log)"
  # flock: two shells building the same workspace at once would corrupt build/ and install/.
  if ! (cd "$UR10_WS" && flock "$UR10_WS/.colcon-build.lock" \
          colcon build --event-handlers console_direct- ) >"$log" 2>&1; then
    _ur10_log "error: colcon build failed; see $log"
    tail -n 30 "$log" >&2
    return 1
  fi
  # Byte-compile the installed modules, as pip does when it installs a wheel: where
  # PYTHONDONTWRITEBYTECODE is set, every node process would otherwise compile them again.
  if ! python3 -m compileall -q "$UR10_WS/install" >>"$log" 2>&1; then
    _ur10_log "error: could not byte-compile $UR10_WS/install; see $log"
    return 1
  fi
  printf '%s\n' "$want" > "$stamp"
}

ur10_env() {
  if [ "${ROS_DISTRO:-}" = "jazzy" ] && [ "${UR10_USE_VENV:-0}" != "1" ] \
     && [ -f /opt/ros/jazzy/setup.bash ] && ! printf '%s' "${AMENT_PREFIX_PATH:-}" | grep -q /opt/ros/; then
    # ROS_DISTRO is set (e.g. by the ros:jazzy image) but the install is not sourced yet.
    # shellcheck disable=SC1091
    set +u; . /opt/ros/jazzy/setup.bash; set -u
  fi
  if [ "${ROS_DISTRO:-}" != "jazzy" ] || [ "${UR10_USE_VENV:-0}" = "1" ]; then
    _ur10_setup_venv || return 1
    # shellcheck disable=SC1091
    . "$UR10_VENV/bin/activate"
    # The wheels install the message packages into the venv; ament_index must see them.
    export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
  fi
  export HOME="${HOME:-$UR10_REPO_ROOT}"
  export ROS_LOG_DIR="${ROS_LOG_DIR:-${TMPDIR:-/tmp}/ur10_ros_log}"
  # Discovery stays on this machine unless the user chose otherwise. ROS_DOMAIN_ID is left
  # as it is (unset: ROS's default domain 0), so that another terminal sees the same graph.
  export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
  # A node killed with SIGKILL stays in discovery until its DDS participant's lease expires,
  # and a node restarted meanwhile sees it as a second writer on its loop topic (it stops):
  # ours announce a 3 s lease instead of Fast DDS's 20 s, unless a profile file is given.
  if [ -z "${FASTRTPS_DEFAULT_PROFILES_FILE:-}" ] \
     && [ "${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}" = rmw_fastrtps_cpp ]; then
    export FASTRTPS_DEFAULT_PROFILES_FILE="$UR10_WS/src/ur10_bringup/config/fastdds_lease.xml"
  fi
  export PYTHONUNBUFFERED=1
  _ur10_build || return 1
  # Make the install space visible without sourcing colcon's setup scripts (which vary with
  # the colcon version); this is what `source install/setup.bash` would add.
  local pkg site
  for pkg in "$UR10_WS"/install/*/; do
    pkg="${pkg%/}"
    [ -d "$pkg/share/ament_index" ] || [ -d "$pkg/share" ] || continue
    case ":${AMENT_PREFIX_PATH:-}:" in *":$pkg:"*) ;; *)
      export AMENT_PREFIX_PATH="$pkg${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;; esac
    # An interface package's type support libraries (ur10_msgs): found through the loader.
    if compgen -G "$pkg/lib/*.so" >/dev/null; then
      case ":${LD_LIBRARY_PATH:-}:" in *":$pkg/lib:"*) ;; *)
        export LD_LIBRARY_PATH="$pkg/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}" ;; esac
    fi
    for site in "$pkg"/lib/python3*/site-packages; do
      [ -d "$site" ] || continue
      case ":${PYTHONPATH:-}:" in *":$site:"*) ;; *)
        export PYTHONPATH="$site${PYTHONPATH:+:$PYTHONPATH}" ;; esac
    done
  done
}
