"""``execute_motion``: send a motion program file to planner_node's ``execute_motion`` action.

Reads and checks the program (the same checks as the planner's ``program_file``), sends it
as an ur10_msgs/action/ExecuteMotion goal, shows its progress (a progress bar on a terminal,
a line per second otherwise), prints the result and exits 0 only when it SUCCEEDED (1 for
any other result, 2 for a bad file or no server). Ctrl-C (SIGINT) or SIGTERM cancels the
goal, waits for the tool to stop on its path and prints the CANCELED result.

Examples::

    execute_motion pick_and_place.yaml                  # replaces what runs (the default)
    execute_motion package://ur10_bringup/config/programs/rounded_square.yaml --queue
    execute_motion prog.yaml --ros-args -r __ns:=/arm1  # the planner of namespace /arm1
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import time
from typing import Any

import rclpy
from rclpy.action import ActionClient
from rclpy.node import Node
from rclpy.utilities import remove_ros_args

from ur10_msgs.action import ExecuteMotion
from ur10_msgs.msg import MotionPrimitive
from ur10_planner.config import resolve_program_path
from ur10_planner.errors import PlannerError
from ur10_planner.goals import MODES, primitive_fields, RESULT_CODES
from ur10_planner.planner_action_node import ACTION_NAME
from ur10_planner.program import load_program

BAR_WIDTH = 30


def goal_from_file(path: str, mode: str) -> ExecuteMotion.Goal:
    """Return the goal of a program file (path or package://...) and a mode.

    Raises:
        PlannerError: the file cannot be read or its program is invalid.
    """
    program = load_program(resolve_program_path(path))
    goal = ExecuteMotion.Goal()
    goal.frame_id = program.frame_id
    goal.mode = MODES.index(mode)
    for motion in program.motions:
        msg = MotionPrimitive()
        for key, value in primitive_fields(motion, program.defaults).items():
            setattr(msg, key, value)
        goal.motions.append(msg)
    return goal


class Progress:
    """Prints the feedback: a bar redrawn in place on a terminal, else a line per second."""

    def __init__(self, stream: Any) -> None:
        self.stream = stream
        self.tty = bool(getattr(stream, 'isatty', lambda: False)())
        self._last = 0.0

    def show(self, fb: Any) -> None:
        """Print one feedback message (ExecuteMotion.Feedback)."""
        err = ('' if math.isnan(fb.position_error) else
               f' |ep| {fb.position_error * 1e3:.2f} mm'
               f' |eo| {fb.orientation_error * 1e3:.2f} mrad')
        text = (f'{fb.progress * 100:5.1f} % motion {fb.primitive_index} '
                f'{fb.primitive_name or ""} {fb.time_left:.1f} s left, '
                f'speed x{fb.speed_scaling:.2f}{err}')
        if self.tty:
            filled = int(round(fb.progress * BAR_WIDTH))
            self.stream.write(f'\r[{"#" * filled}{"." * (BAR_WIDTH - filled)}] {text}\033[K')
            self.stream.flush()
        elif time.monotonic() - self._last >= 1.0:
            self._last = time.monotonic()
            print(text, file=self.stream, flush=True)

    def end(self) -> None:
        """Finish the bar's line."""
        if self.tty:
            self.stream.write('\n')
            self.stream.flush()


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``execute_motion``; returns the exit code."""
    argv = list(sys.argv if argv is None else argv)
    parser = argparse.ArgumentParser(
        prog='execute_motion', description="Send a motion program to planner_node's "
        "execute_motion action and follow it to its result.")
    parser.add_argument('program', help='the program file (YAML, docs/motion_programs.md) '
                        'or package://<pkg>/<path>')
    group = parser.add_mutually_exclusive_group()
    group.add_argument('--queue', action='store_true',
                       help='run it after what is queued (default: replace what runs)')
    group.add_argument('--reject', action='store_true',
                       help='let the planner refuse it while a motion runs')
    parser.add_argument('--server-timeout', type=float, default=10.0, metavar='S',
                        help='s to wait for the action server (default 10)')
    args = parser.parse_args(remove_ros_args(argv)[1:])
    mode = 'queue' if args.queue else 'reject' if args.reject else 'replace'
    try:
        goal = goal_from_file(args.program, mode)
    except (PlannerError, OSError) as err:
        print(f'execute_motion: {err}', file=sys.stderr)
        return 2

    stop: list[int] = []
    previous = {sig: signal.signal(sig, lambda signum, _f: stop.append(signum))
                for sig in (signal.SIGINT, signal.SIGTERM)}
    rclpy.init(args=argv, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = Node('execute_motion_client')
    client = ActionClient(node, ExecuteMotion, ACTION_NAME)
    progress = Progress(sys.stdout)
    try:
        name = node.resolve_topic_name(ACTION_NAME)
        if not client.wait_for_server(timeout_sec=args.server_timeout):
            print(f'execute_motion: no action server {name} within {args.server_timeout:g} s',
                  file=sys.stderr)
            return 2
        print(f'sending {args.program} ({len(goal.motions)} motions, mode {mode}) to {name}',
              flush=True)
        sent = client.send_goal_async(goal, feedback_callback=lambda m: progress.show(m.feedback))
        while not sent.done():
            rclpy.spin_once(node, timeout_sec=0.05)
        handle = sent.result()
        if handle is None or not handle.accepted:
            print('execute_motion: the goal was not accepted', file=sys.stderr)
            return 1
        result_future = handle.get_result_async()
        canceling = False
        while not result_future.done():
            rclpy.spin_once(node, timeout_sec=0.05)
            if stop and not canceling:
                canceling = True
                progress.end()
                print('canceling: the tool stops on its path', flush=True)
                handle.cancel_goal_async()
        progress.end()
        result = result_future.result().result
        code = RESULT_CODES[result.error_code] if 0 <= result.error_code < len(RESULT_CODES) \
            else str(result.error_code)
        p = result.final_desired_pose.pose.position
        errors = ('' if math.isnan(result.final_position_error) else
                  f'; final |ep| {result.final_position_error * 1e3:.3f} mm, |eo| '
                  f'{result.final_orientation_error * 1e3:.3f} mrad')
        print(f'{code}: {result.message} (desired pose at the end [{p.x:.4f}, {p.y:.4f}, '
              f'{p.z:.4f}] m{errors})', flush=True)
        return 0 if code == 'SUCCEEDED' else 1
    finally:
        client.destroy()
        node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)


if __name__ == '__main__':
    raise SystemExit(main())
