"""The topics of the UR10 node graph (docs/design.md) and their message types, as plain strings.

Shared by the recorder node (which subscribes to them) and the analysis (which finds them in a
bag). Names are relative, as the nodes publish them, except the ROS-wide ``/diagnostics``;
a bag stores the fully resolved names (``/joint_states`` or ``/ns/joint_states``).
"""

from __future__ import annotations

JOINT_STATES = 'joint_states'
COMMANDS = 'forward_velocity_controller/commands'
DESIRED_POSE = 'desired_pose'
DESIRED_TWIST = 'desired_twist'
PLANNED_PATH = 'planned_path'
GOAL_POSE = 'goal_pose'
TCP_POSE = 'tcp_pose'
CONTROLLER_STATE_PRIVATE = '~/controller_state'
"""controller_node's state topic, as it publishes it (private: one per controller)."""
CONTROLLER_STATE = 'controller_node/controller_state'
"""The same topic as the graph's other nodes name it (relative: a namespaced graph has its
own; a controller started under another node name needs a remap for them)."""
LOCKSTEP_ANSWER = 'lockstep_answer'
SPEED_SCALING = 'speed_scaling_state_broadcaster/speed_scaling'
EXECUTE_MOTION_STATUS = 'execute_motion/_action/status'
EXECUTE_MOTION_FEEDBACK = 'execute_motion/_action/feedback'
CLOCK = '/clock'
DIAGNOSTICS = '/diagnostics'

DEFAULT_TOPIC_TYPES: dict[str, str] = {
    JOINT_STATES: 'sensor_msgs/msg/JointState',
    COMMANDS: 'std_msgs/msg/Float64MultiArray',
    DESIRED_POSE: 'geometry_msgs/msg/PoseStamped',
    DESIRED_TWIST: 'geometry_msgs/msg/TwistStamped',
    PLANNED_PATH: 'nav_msgs/msg/Path',
    GOAL_POSE: 'geometry_msgs/msg/PoseStamped',
    TCP_POSE: 'geometry_msgs/msg/PoseStamped',
    CONTROLLER_STATE: 'ur10_msgs/msg/ControllerState',
    SPEED_SCALING: 'std_msgs/msg/Float64',
    EXECUTE_MOTION_STATUS: 'action_msgs/msg/GoalStatusArray',
    EXECUTE_MOTION_FEEDBACK: 'ur10_msgs/action/ExecuteMotion_FeedbackMessage',
    DIAGNOSTICS: 'diagnostic_msgs/msg/DiagnosticArray',
}
"""Relative topic name -> ROS 2 message type of every topic of docs/design.md's graph."""

TRANSIENT_LOCAL_TOPICS: frozenset[str] = frozenset({PLANNED_PATH, EXECUTE_MOTION_STATUS})
"""Topics published with transient-local durability: a late subscriber must ask for it too."""


def parse_topic_spec(spec: str) -> tuple[str, str | None]:
    """Split a ``'name'`` or ``'name:pkg/msg/Type'`` topic entry of the recorder's list.

    Args:
        spec: a topic name, optionally followed by ``:`` and its message type.

    Returns:
        ``(name, type)``; the type is the known one for the graph's topics, None when unknown.

    Raises:
        ValueError: empty name or a malformed type.
    """
    name, sep, typ = spec.strip().partition(':')
    name = name.strip()
    if not name:
        raise ValueError(f'empty topic name in {spec!r}')
    if sep:
        typ = typ.strip()
        parts = typ.split('/')
        if len(parts) == 2:
            parts = [parts[0], 'msg', parts[1]]
        if len(parts) != 3 or not all(parts) or parts[1] != 'msg':
            raise ValueError(f'topic type must be pkg/msg/Type, got {typ!r} in {spec!r}')
        return name, '/'.join(parts)
    return name, DEFAULT_TOPIC_TYPES.get(name)


def relative_name(resolved: str, namespace: str = '') -> str:
    """Return the graph-relative name of a resolved topic name (``'/ns/joint_states'``).

    Args:
        resolved: the fully resolved name stored in a bag.
        namespace: the namespace to strip (``'/ns'``); '' strips only the leading slash.

    Returns:
        e.g. ``'joint_states'``; ``'/diagnostics'`` stays absolute.
    """
    if resolved == DIAGNOSTICS:
        return resolved
    ns = namespace.rstrip('/')
    if ns and resolved.startswith(ns + '/'):
        return resolved[len(ns) + 1:]
    return resolved.lstrip('/')


def status_namespace(status_name: str) -> str | None:
    """The namespace of a /diagnostics status of this workspace's nodes, or None.

    ``'/arm1/controller_node: eq 52 pose control'`` gives ``'/arm1'``, a node in the root
    namespace ``''``; a status not named ``'/<node>: ...'`` (another system's) gives None.
    """
    node, sep, _ = status_name.partition(':')
    if not sep or not node.startswith('/'):
        return None
    return node.rsplit('/', 1)[0]


def status_node_name(status_name: str) -> str:
    """The node name (without namespace) of a /diagnostics status of this workspace's nodes.

    Their statuses are named ``'<fully qualified node name>: <what>'``, e.g.
    ``'/arm1/controller_node: eq 52 pose control'`` gives ``'controller_node'``.
    """
    return status_name.split(':', 1)[0].rsplit('/', 1)[-1]
