# The UR10 workspace on the official ROS 2 Jazzy image: builds ur10_ws with colcon and runs
# the main job (./run_experiment.sh) by default, writing the bag, plots and report to /out.
#
#   docker build -f docker/Dockerfile -t ur10_ws:jazzy .        (from the repository root)
#   docker run --rm --network none -v "$PWD/runs:/out" ur10_ws:jazzy
#
# or docker/run.sh, which does both. The context is the repository root (see .dockerignore).
FROM ros:jazzy-ros-base

SHELL ["/bin/bash", "-o", "pipefail", "-c"]

# What the nodes need beyond ros-base (package.xml exec_depends; rclpy, the message packages
# and colcon are in the base image). Versions come from the Jazzy / Ubuntu 24.04 archives of
# the base image's date: apt versions are not pinned because those archives drop old ones.
# hadolint ignore=DL3008
RUN apt-get update \
    && apt-get install -y --no-install-recommends \
       python3-pip python3-numpy python3-scipy python3-matplotlib python3-yaml \
    && rm -rf /var/lib/apt/lists/*

# Not packaged for rosdep: the bag writer/reader and the MCAP readers the analysis and the
# tests use, pinned to requirements.txt (with their compiled dependencies; numpy stays the
# system one). --break-system-packages: Ubuntu 24.04 marks its Python as externally managed.
RUN pip install --no-cache-dir --break-system-packages \
       rosbags==0.11.9 mcap==1.6.0 mcap-ros2-support==0.6.0 \
       apsw==3.54.1.0 backports.zstd==1.8.1 lz4==4.4.5 ruamel.yaml==0.19.1 zstandard==0.26.0

WORKDIR /ur10
COPY requirements.txt run_experiment.sh ./
COPY scripts/ scripts/
COPY ur10_ws/src/ ur10_ws/src/
COPY docker/entrypoint.sh /usr/local/bin/ur10-entrypoint

# scripts/env.sh with ROS_DISTRO=jazzy uses /opt/ros/jazzy (no venv) and runs colcon build;
# building through it records the source hash, so the container does not build again.
RUN source /opt/ros/jazzy/setup.bash \
    && source scripts/env.sh \
    && ur10_env \
    && test -x ur10_ws/install/ur10_sim/lib/ur10_sim/sim_node

ENV UR10_OUTPUT_ROOT=/out
VOLUME ["/out"]
ENTRYPOINT ["/usr/local/bin/ur10-entrypoint"]
CMD ["./run_experiment.sh"]
