"""log_line throttles a repeated kind of line without hiding another kind logged after it."""

from __future__ import annotations

from ur10_ros.ros_node import log_line


class Logger:
    def __init__(self, name: str) -> None:
        self.name = name
        self.lines: list[tuple[str, str]] = []

    def info(self, text: str) -> None:
        self.lines.append(('info', text))

    def warning(self, text: str) -> None:
        self.lines.append(('warning', text))

    def error(self, text: str) -> None:
        self.lines.append(('error', text))


def test_throttle_is_per_kind_of_line_and_logger() -> None:
    log = Logger('test_log_line_a')
    for _ in range(3):
        log_line(log, 1, 'lockstep: no command for 2.0 s; stepping without one', 1.0)
        log_line(log, 1, 'no command for command_timeout: arm stopped', 1.0)
        log_line(log, 2, 'refused command (arm stopped): not 6 values', 1.0)
    log_line(log, 0, 'controlling')
    log_line(log, 0, 'controlling')  # not throttled
    assert log.lines == [
        ('warning', 'lockstep: no command for 2.0 s; stepping without one'),
        ('warning', 'no command for command_timeout: arm stopped'),
        ('error', 'refused command (arm stopped): not 6 values'),
        ('info', 'controlling'), ('info', 'controlling')]
    other = Logger('test_log_line_b')  # another node's logger has its own throttle
    log_line(other, 1, 'lockstep: no command for 2.0 s; stepping without one', 1.0)
    assert other.lines == [('warning', 'lockstep: no command for 2.0 s; stepping without one')]
