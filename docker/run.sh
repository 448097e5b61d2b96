#!/usr/bin/env bash
# Build the UR10 image (ROS 2 Jazzy) and run the main job in it.
#
#   docker/run.sh [run_experiment.sh args...]     e.g. docker/run.sh --no-animation
#
# Output: ./runs/<date-time>/ of the repository (bag/, analysis/report.md, logs/), or under
# $UR10_DOCKER_OUT. UR10_IMAGE names the image (default ur10_ws:jazzy); UR10_DOCKER_BUILD=0
# skips the build. The container has no network (--network none): DDS runs on its loopback.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
image="${UR10_IMAGE:-ur10_ws:jazzy}"
out="${UR10_DOCKER_OUT:-$repo/runs}"

command -v docker >/dev/null 2>&1 || { echo 'docker/run.sh: docker is not installed' >&2; exit 1; }
if [ "${UR10_DOCKER_BUILD:-1}" != 0 ]; then
  docker build -f "$repo/docker/Dockerfile" -t "$image" "$repo"
fi
mkdir -p "$out"
out="$(cd "$out" && pwd)"
echo "docker/run.sh: output goes to $out/<date-time>/ (mounted as /out)"
tty=()
[ -t 0 ] && [ -t 1 ] && tty=(-it)
docker run --rm ${tty[@]+"${tty[@]}"} --network none -v "$out:/out" "$image" \
  ./run_experiment.sh "$@"
