"""loop_container: sim_node, controller_node and planner_node in one process (composition).

The loop's nodes spun by one executor, as a ROS 2 component container runs them, with the
loop's two hops delivered by direct calls besides DDS: each joint state the sim publishes is
handed to the planner and the controller in the sim's loop thread, each command straight back
to the sim, and each desired sample from the planner to the controller (rclcpp calls this
intra-process communication; rclpy has none). Every message still goes out on its topic, so a
recorder, ``ros2 topic echo`` or RViz see the same graph as with separate processes; what
changes is that no joint state waits for a scheduler: it is answered before the next one is
due, on two slow cores as on fast ones, and the whole loop costs one process.

The nodes keep their names, parameters and topics (a params file's ``sim_node`` /
``controller_node`` / ``planner_node`` sections apply as usual). In this process the sim takes
commands only from its controller, and the controller joint states only from its sim; fault
isolation needs separate processes (``ros2 run`` each node), which is also how the controller
drives a real arm through ur_robot_driver.

It refuses to start (exit 2) when the three nodes' ``model`` or ``tf_prefix`` differ, naming
each node's value (:func:`compose`): joint_states cannot show a joint convention, so nodes
that disagree on it would move the arm to wrong poses, smoothly, and with different prefixes
the controller would refuse every joint state.

When the planner finishes (``exit_when_done``) with code 0, it is destroyed and the loop goes
on holding the last desired pose; with any other code the process exits with it.

Usage::

    ros2 run ur10_bringup loop_container --ros-args --params-file SCENARIO.yaml
"""

from __future__ import annotations

from ur10_controller.controller_node import ControllerNode
from ur10_planner.planner_node import PlannerNode
from ur10_ros.ros_node import ConfigurationError, run_nodes
from ur10_sim.sim_node import SimNode


def compose() -> list[ControllerNode | PlannerNode | SimNode]:
    """Create the three nodes and connect the loop's direct paths; return them.

    Raises:
        ConfigurationError: a node's parameters are invalid, or the nodes' ``model`` (joint
            convention) or ``tf_prefix`` differ (the nodes built so far are destroyed).
    """
    built: list[ControllerNode | PlannerNode | SimNode] = []
    try:
        controller = ControllerNode(local_inputs=True)
        built.append(controller)
        planner = PlannerNode(local_joint_states=True)
        built.append(planner)
        planner.finish_keeps_process = True
        planner.desired_sinks.append(controller.on_desired_bytes)
        sim = SimNode(local_commands=True)
        built.append(sim)
        agreed = {
            'the joint convention (parameter model)': {
                'sim_node': sim.model_name, 'controller_node': controller.model_name,
                'planner_node': planner.cfg.model},
            'the joint and frame names (parameter tf_prefix)': {
                'sim_node': sim.runtime.config.tf_prefix,
                'controller_node': controller.runtime.settings.tf_prefix,
                'planner_node': planner.cfg.tf_prefix},
        }
        for what, values in agreed.items():
            if len(set(values.values())) > 1:
                raise ConfigurationError(f'the nodes disagree on {what}: ' + ', '.join(
                    f"{node} '{value}'" for node, value in values.items()))
    except Exception:
        for node in reversed(built):
            node.destroy_node()
        raise
    controller.command_sinks.append(sim.on_command_bytes)
    controller.answer_sinks.append(sim.on_lockstep_answer)
    # The planner first: in lockstep it sends the samples this joint state needs before the
    # controller answers it.
    sim.joint_state_sinks.extend([planner.on_joint_state_bytes, controller.on_joint_state_bytes])
    # The sim's loop starts once everything is wired and the process is set up (run_nodes
    # calls its start_loop).
    # Destroyed in reverse order: the sim (and its loop thread, which calls the others) first.
    return [controller, planner, sim]


def main(args: list[str] | None = None) -> int:
    """Run the composed loop until SIGINT / SIGTERM; return the exit code."""
    return run_nodes(compose, args)


if __name__ == '__main__':
    raise SystemExit(main())
