"""ROS-free bag writing for the recorder: rosbag2 (MCAP storage) through rosbags, crash-tolerant.

The recorder node hands this module the wire (CDR) bytes of every message it receives; this
module owns the rosbags :class:`~rosbags.rosbag2.Writer` and makes three guarantees:

* no ``with Writer(...)`` block: an exception elsewhere never aborts (and deletes) the bag;
  :meth:`BagRecorder.close` always tries to finish the file and write ``metadata.yaml``;
* :meth:`BagRecorder.flush` forces the pending MCAP chunk to disk (rosbags only closes a chunk
  once it holds 1 MiB, so without it a SIGKILL would lose up to 1 MiB of messages): called
  every ``flush_period`` by the node, at most that much data is lost after SIGKILL, and
  :func:`ur10_analysis.salvage.salvage_bag` turns the remains into a valid bag;
* each topic's connection carries the publishers' offered QoS profiles, serialized the way
  rosbag2 Jazzy does (metadata version 9, QoS policies by name).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from rosbags.interfaces import (
    Connection,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores

from ur10_analysis.errors import BagWriteError
from ur10_analysis.own_types import register_own_types

BAG_VERSION: Literal[9] = 9
"""rosbag2 metadata version written (Jazzy's: QoS policies serialized by name)."""

_NS_PER_S = 1_000_000_000


def qos_time(nanoseconds: int) -> QosTime:
    """Return a rosbags QosTime of a duration in ns (infinite stays 9223372036 s 854775807 ns)."""
    ns = max(0, int(nanoseconds))
    return QosTime(ns // _NS_PER_S, ns % _NS_PER_S)


def make_qos(history: int, depth: int, reliability: int, durability: int,
             deadline_ns: int, lifespan_ns: int, liveliness: int,
             liveliness_lease_duration_ns: int,
             avoid_ros_namespace_conventions: bool = False) -> Qos:
    """Return a rosbags Qos from rmw policy values (the integers of rmw / rclpy's enums).

    Args:
        history: rmw_qos_history_policy_e value (0 system default, 1 keep last, 2 keep all,
            3 unknown).
        depth: history depth (0 when the middleware does not report it).
        reliability: rmw_qos_reliability_policy_e value.
        durability: rmw_qos_durability_policy_e value.
        deadline_ns: deadline in ns.
        lifespan_ns: lifespan in ns.
        liveliness: rmw_qos_liveliness_policy_e value.
        liveliness_lease_duration_ns: lease duration in ns.
        avoid_ros_namespace_conventions: the QoS flag of the same name.

    Returns:
        The profile; unknown policy values map to UNKNOWN.
    """
    def pick(enum: Any, value: int) -> Any:
        try:
            return enum(int(value))
        except ValueError:
            return enum.UNKNOWN

    return Qos(pick(QosHistory, history), int(depth), pick(QosReliability, reliability),
               pick(QosDurability, durability), qos_time(deadline_ns), qos_time(lifespan_ns),
               pick(QosLiveliness, liveliness), qos_time(liveliness_lease_duration_ns),
               bool(avoid_ros_namespace_conventions))


@dataclass
class TopicRecord:
    """What the recorder knows of one recorded topic."""

    name: str
    msgtype: str
    connection: Connection
    count: int = 0


class BagRecorder:
    """A rosbag2 bag (MCAP storage) being written from serialized messages.

    Usage: ``rec = BagRecorder(path); rec.open(); rec.add_topic(...); rec.write(...)``,
    ``rec.flush()`` periodically, ``rec.close()`` at the end (also after an error).
    """

    def __init__(self, path: str | Path) -> None:
        """Prepare a bag at ``path`` (a folder that must not exist or be empty).

        Raises:
            BagWriteError: ``path`` exists and is not an empty folder.
        """
        self.path = Path(path)
        if self.path.exists():
            if not self.path.is_dir() or any(self.path.iterdir()):
                raise BagWriteError(f'output folder {self.path} exists and is not empty')
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        register_own_types(self.typestore)  # the action's feedback, when installed
        self.topics: dict[str, TopicRecord] = {}
        self._writer: Writer | None = None
        self._closed = False

    @property
    def is_open(self) -> bool:
        """True between :meth:`open` and :meth:`close`."""
        return self._writer is not None

    def open(self, custom_data: Mapping[str, str] | None = None) -> None:
        """Create the bag folder and the MCAP file.

        Args:
            custom_data: key -> value strings for metadata.yaml's ``custom_data``.

        Raises:
            BagWriteError: the folder cannot be created.
        """
        if self.path.exists():
            self.path.rmdir()  # empty (checked in __init__); rosbags insists on creating it
        writer = Writer(self.path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        for key, value in (custom_data or {}).items():
            writer.set_custom_data(key, value)
        try:
            writer.open()
        except Exception as err:  # rosbags raises WriterError and OSError subclasses
            raise BagWriteError(f'cannot create bag {self.path}: {err}') from err
        self._writer = writer

    def has_topic(self, name: str) -> bool:
        """True when ``name`` (resolved) has a connection in the bag."""
        return name in self.topics

    def add_topic(self, name: str, msgtype: str, offered_qos: list[Qos]) -> None:
        """Add a topic (connection) with its publishers' offered QoS profiles.

        Args:
            name: fully resolved topic name, e.g. ``'/joint_states'``.
            msgtype: ROS 2 type, e.g. ``'sensor_msgs/msg/JointState'`` (must be in the Jazzy
                typestore: the message definition and hash come from it).
            offered_qos: one profile per publisher (may be empty).

        Raises:
            BagWriteError: bag not open, unknown type or topic added twice.
        """
        if self._writer is None:
            raise BagWriteError('bag is not open')
        if name in self.topics:
            raise BagWriteError(f'topic {name} added twice')
        try:
            conn = self._writer.add_connection(name, msgtype, typestore=self.typestore,
                                               offered_qos_profiles=offered_qos)
        except Exception as err:  # rosbags raises WriterError / KeyError for unknown types
            raise BagWriteError(f'cannot add topic {name} ({msgtype}): {err}') from err
        self.topics[name] = TopicRecord(name, msgtype, conn)

    def write(self, name: str, log_time_ns: int, data: bytes | memoryview) -> None:
        """Append one serialized (CDR, as received) message of topic ``name``.

        Args:
            name: a topic added with :meth:`add_topic`.
            log_time_ns: receive time in ns (the bag's log time).
            data: the wire bytes, stored as they are.

        Raises:
            BagWriteError: bag not open or topic unknown.
        """
        if self._writer is None:
            raise BagWriteError('bag is not open')
        rec = self.topics.get(name)
        if rec is None:
            raise BagWriteError(f'topic {name} was not added')
        self._writer.write(rec.connection, int(log_time_ns), data)
        rec.count += 1

    def flush(self) -> None:
        """Force every message written so far to the file (the OS page cache).

        Closes rosbags' pending MCAP chunk when it holds messages (a complete chunk record with
        its message indexes) and flushes the file buffer. After it, a SIGKILL loses nothing
        written before the call.
        """
        if self._writer is None or self._writer.storage is None:
            return
        storage: Any = self._writer.storage
        chunk = getattr(storage, 'chunk', None)
        # Only chunks with messages: an empty one would carry start time 2**63-1 > end time 0.
        if chunk is not None and chunk.msgs and hasattr(storage, 'close_chunk'):
            storage.close_chunk()
        bio = getattr(storage, 'bio', None)
        if bio is not None:
            bio.flush()

    def close(self) -> dict[str, int]:
        """Finish the MCAP file (summary, footer) and write ``metadata.yaml``; idempotent.

        Returns:
            message count per topic.

        Raises:
            BagWriteError: the bag could not be finished (the data flushed so far stays on disk
                and can be salvaged).
        """
        counts = {name: rec.count for name, rec in self.topics.items()}
        writer, self._writer = self._writer, None
        if writer is None or self._closed:
            return counts
        self._closed = True
        try:
            writer.close()
        except Exception as err:  # keep the file: never abort() (which would delete it)
            raise BagWriteError(f'could not finish bag {self.path}: {err}') from err
        return counts
