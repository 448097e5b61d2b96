"""ROS-native use: what `ros2 run <package> <executable>` needs, and each node's params file.

The issue: "colcon build followed by ros2 run <package> <executable> works for every node
(each node's default name equals its executable's name ...; each exits 0 on SIGINT)", and "a
parameter YAML per node under config/ that --ros-args --params-file accepts", documented in
docs/parameters.md (generated from the nodes' schemas).

``ros2 run`` resolves ``<ament prefix of package>/lib/<package>/<executable>`` (ros2pkg's
get_executable_path); these tests resolve the same path through ament_index_python and run
what they find, over real DDS on loopback (ROS domain ``ros_domain('ros_native')``). Every
node process is started in its own process group (graph_harness.Processes) and stopped with
SIGINT to that group (as a terminal's Ctrl-C, and run_graph.sh, do).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
import math
import os
from pathlib import Path
import re
import shutil
import signal
import subprocess
import time
from typing import Any

from ament_index_python.packages import (
    get_package_prefix,
    get_package_share_directory,
    get_packages_with_prefixes,
)
from graph_harness import Proc, Processes, ros_domain, ros_env, Stopped, wait_for_node
import pytest
from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
import yaml

from ur10_ros.testing_node import ros_context

WS = Path(__file__).resolve().parents[3]
README = WS.parent / 'README.md'
PARAMETER_DOCS = WS.parent / 'docs' / 'parameters.md'
INSTALL = WS / 'install'
DOMAIN = ros_domain('ros_native')
PACKAGES = ('ur10_kinematics', 'ur10_ros', 'ur10_sim', 'ur10_planner', 'ur10_controller',
            'ur10_analysis', 'ur10_bringup')
INTERFACE_PACKAGES = ('ur10_msgs',)  # ament_cmake + rosidl
NODES = {  # executable -> package; the node's default name is the executable's name
    'sim_node': 'ur10_sim',
    'planner_node': 'ur10_planner',
    'controller_node': 'ur10_controller',
    'recorder_node': 'ur10_analysis',
}
EXECUTABLES = {
    'ur10_kinematics': {'fk', 'ik', 'generate_urdf'},
    'ur10_ros': set(),
    'ur10_sim': {'sim_node'},
    'ur10_planner': {'planner_node', 'plan_report_test', 'plan_program', 'execute_motion'},
    'ur10_controller': {'controller_node'},
    'ur10_analysis': {'recorder_node', 'salvage_bag', 'analyze_bag'},
    'ur10_bringup': {'run_graph.sh', 'run_graph', 'loop_container', 'offline_experiment'},
}
# Declared by rclpy itself, not by our nodes.
BUILTIN_PARAMETERS = {'use_sim_time', 'start_type_description_service'}
DECLARED: dict[str, dict[str, Any]] = {}  # executable -> its declared parameters and values
START_TIMEOUT = 40.0  # s until the node shows up in the graph (2 shared cores, cold caches)


def ros2_run_path(package: str, executable: str) -> Path:
    """What `ros2 run package executable` executes (ros2pkg.api.get_executable_path)."""
    return Path(get_package_prefix(package)) / 'lib' / package / executable


def console_scripts(package: str) -> set[str]:
    """The console_scripts names declared in the package's setup.py."""
    text = (WS / 'src' / package / 'setup.py').read_text(encoding='utf-8')
    return set(re.findall(r"'([A-Za-z0-9_]+) = [A-Za-z0-9_.]+:[A-Za-z0-9_]+'", text))


def test_colcon_sees_every_package_as_ament_python() -> None:
    colcon = shutil.which('colcon')
    if colcon is None:
        pytest.skip('colcon is not on PATH')
    proc = subprocess.run([colcon, 'list'], cwd=WS, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    listed = {line.split()[0]: line.split()[-1] for line in proc.stdout.splitlines() if line}
    want = {pkg: '(ros.ament_python)' for pkg in PACKAGES}
    want.update({pkg: '(ros.ament_cmake)' for pkg in INTERFACE_PACKAGES})
    assert listed == want, proc.stdout


@pytest.mark.parametrize('package', INTERFACE_PACKAGES)
def test_interface_package_is_in_the_ament_index(package: str) -> None:
    prefix = Path(get_package_prefix(package))
    assert prefix == INSTALL / package
    index = prefix / 'share' / 'ament_index' / 'resource_index'
    assert (index / 'packages' / package).is_file()
    assert 'action/ExecuteMotion.action' in (index / 'rosidl_interfaces' / package).read_text()
    from ur10_msgs.action import ExecuteMotion
    assert ExecuteMotion.Result.GOAL_TOLERANCE == 9


@pytest.mark.parametrize('package', PACKAGES)
def test_ament_index_resolves_the_package_prefix(package: str) -> None:
    prefix = Path(get_package_prefix(package))
    assert prefix == INSTALL / package, (
        f'{package} resolves to {prefix}, not this workspace: is AMENT_PREFIX_PATH from '
        f'scripts/env.sh (or install/setup.bash)?')
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / package).is_file()
    assert get_packages_with_prefixes()[package] == str(prefix)
    share = Path(get_package_share_directory(package))
    assert (share / 'package.xml').is_file()


@pytest.mark.parametrize('package', PACKAGES)
def test_every_executable_is_where_ros2_run_looks(package: str) -> None:
    assert console_scripts(package) <= EXECUTABLES[package], 'update EXECUTABLES'
    for exe in sorted(EXECUTABLES[package]):
        path = ros2_run_path(package, exe)
        assert path.is_file(), f'{path} missing'
        assert os.access(path, os.X_OK), f'{path} is not executable'
        shebang = path.read_text(encoding='utf-8').splitlines()[0]
        assert shebang.startswith('#!'), path
        interpreter = shebang[2:].split()[0]
        assert Path(interpreter).exists() or interpreter == '/usr/bin/env', shebang
    ros2 = shutil.which('ros2')
    if ros2 is not None:  # a real ROS install: ask ros2 itself
        proc = subprocess.run([ros2, 'pkg', 'executables', package], capture_output=True,
                              text=True, timeout=60)
        assert proc.returncode == 0, proc.stderr
        assert {line.split()[1] for line in proc.stdout.splitlines() if line.strip()} >= (
            console_scripts(package))


@pytest.mark.parametrize('exe', sorted(NODES))
def test_node_params_file_is_installed_and_documented(exe: str) -> None:
    share = Path(get_package_share_directory(NODES[exe]))
    installed = share / 'config' / f'{exe}.yaml'
    source = WS / 'src' / NODES[exe] / 'config' / f'{exe}.yaml'
    assert installed.is_file(), f'{installed} missing (setup.py data_files, colcon build)'
    assert installed.read_text(encoding='utf-8') == source.read_text(encoding='utf-8')
    doc = yaml.safe_load(source.read_text(encoding='utf-8'))
    assert set(doc) <= {exe, '/**'} and len(doc) == 1, f'one section, {exe!r} or /**'
    params = next(iter(doc.values()))['ros__parameters']
    assert params, 'no parameters'


# --- real node processes -----------------------------------------------------------------


class Graph(Node):
    """The test's own node: sees the graph and calls the nodes' parameter services."""

    def __init__(self, context: Context) -> None:
        super().__init__('ros_native_test_probe', context=context)
        self.spinner = SingleThreadedExecutor(context=context)
        self.spinner.add_node(self)

    def wait_for_node(self, name: str, proc: Proc) -> None:
        wait_for_node(self, name, START_TIMEOUT, alive=[proc])

    def call(self, srv_type: Any, name: str, request: Any) -> Any:
        client = self.create_client(srv_type, name)
        try:
            assert client.wait_for_service(timeout_sec=20.0), f'no service {name}'
            future = client.call_async(request)
            self.spinner.spin_until_future_complete(future, timeout_sec=20.0)
            assert future.done(), f'{name} did not answer'
            return future.result()
        finally:
            self.destroy_client(client)

    def parameters(self, node: str) -> dict[str, Any]:
        listed = self.call(ListParameters, f'/{node}/list_parameters', ListParameters.Request())
        names = [n for n in listed.result.names if n not in BUILTIN_PARAMETERS
                 and not n.startswith('qos_overrides.')]
        out: dict[str, Any] = {}
        for name in names:
            # One at a time: a parameter declared with a type but no value (planner_node's
            # goal_*) makes the service answer an empty list for the whole request.
            request = GetParameters.Request()
            request.names = [name]
            values = self.call(GetParameters, f'/{node}/get_parameters', request).values
            out[name] = parameter_value_to_python(values[0]) if values else None
        return out


@pytest.fixture(scope='module')
def graph() -> Iterator[Graph]:
    with ros_context(DOMAIN) as context:
        probe = Graph(context)
        try:
            yield probe
        finally:
            probe.spinner.shutdown()
            probe.destroy_node()


@pytest.fixture
def start(tmp_path: Path) -> Iterator[Callable[..., Proc]]:
    """``start(exe, args)``: the installed node as `ros2 run` would find it, in its own process
    group, in tmp_path; whatever still runs at the end is stopped."""
    with Processes(tmp_path, ros_env(DOMAIN), cwd=tmp_path) as procs:
        yield lambda exe, args: procs.start(exe, [str(ros2_run_path(NODES[exe], exe)), *args])


def stop(proc: Proc) -> Stopped:
    """SIGINT to the node's process group (SIGTERM, SIGKILL after 20 s, 5 s)."""
    return proc.stop(signal.SIGINT, timeout=20.0)


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, float) or isinstance(b, float):
        return isinstance(a, float) and isinstance(b, float) and math.isclose(a, b)
    return bool(a == b)


@pytest.mark.parametrize('exe', sorted(NODES))
def test_node_default_name_is_its_executable_and_sigint_exits_0(
        exe: str, graph: Graph, start: Callable[..., Proc]) -> None:
    proc = start(exe, [])  # no parameters at all: every default
    graph.wait_for_node(exe, proc)
    assert proc.alive()
    s = stop(proc)
    assert s.code == 0 and s.by == 'SIGINT', f'{exe} exited {s.code} on SIGINT:\n{s.output}'


@pytest.mark.parametrize('exe', sorted(NODES))
def test_node_accepts_its_params_file(exe: str, graph: Graph, tmp_path: Path,
                                      start: Callable[..., Proc]) -> None:
    package = NODES[exe]
    params_file = Path(get_package_share_directory(package)) / 'config' / f'{exe}.yaml'
    expected = next(iter(yaml.safe_load(params_file.read_text(encoding='utf-8')).values()))[
        'ros__parameters']
    args = ['--ros-args', '--params-file', str(params_file)]
    if exe == 'recorder_node':
        args += ['-p', f'output_dir:={tmp_path / "bag"}']
        expected = dict(expected, output_dir=str(tmp_path / 'bag'))
    proc = start(exe, args)
    graph.wait_for_node(exe, proc)
    declared = graph.parameters(exe)
    DECLARED[exe] = declared
    time.sleep(2.0)  # a node that refuses its parameters exits within this
    assert proc.alive(), f'{exe} stopped with its own params file:\n{proc.tail()}'
    s = stop(proc)
    assert s.code == 0 and s.by == 'SIGINT', f'{exe} exited {s.code} on SIGINT:\n{s.output}'
    # Every key of the file is a declared parameter (ROS ignores misspelt ones silently) and
    # the node runs with the file's value.
    unknown = sorted(set(expected) - set(declared))
    assert not unknown, f'{params_file.name}: not parameters of {exe}: {unknown}'
    for name, value in expected.items():
        assert _same(declared[name], value), f'{name}: node has {declared[name]!r}, file {value!r}'


@pytest.mark.parametrize('exe', sorted(NODES))
def test_parameter_reference_lists_exactly_what_the_node_declares(
        exe: str, graph: Graph, start: Callable[..., Proc]) -> None:
    if exe not in DECLARED:  # run alone: ask a node started with its defaults
        proc = start(exe, [])
        graph.wait_for_node(exe, proc)
        DECLARED[exe] = graph.parameters(exe)
        stop(proc)
    heading = f'## {exe} (`ros2 run {NODES[exe]} {exe}`)'
    section = re.search(rf'^{re.escape(heading)}\n(.*?)(?=^## |\Z)',
                        PARAMETER_DOCS.read_text(encoding='utf-8'), flags=re.S | re.M)
    assert section is not None, f'{PARAMETER_DOCS} has no "{heading}" section'
    documented = set(re.findall(r'^\| `([a-z_0-9]+)` \|', section.group(1), flags=re.M))
    assert documented == set(DECLARED[exe]) - BUILTIN_PARAMETERS, exe
