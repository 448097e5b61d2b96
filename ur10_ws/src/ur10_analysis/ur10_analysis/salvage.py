"""Salvage a bag whose recorder was killed: read what is readable, write a valid bag.

A SIGKILLed recorder leaves a bag folder without ``metadata.yaml`` and an MCAP file without
summary and footer, possibly cut in the middle of a record. This module scans the MCAP
records from the start (its own scanner, tolerant of a truncated tail; uncompressed, zstd and
lz4 chunks; a cut uncompressed chunk yields its complete messages), collects the schemas,
channels (with their offered QoS metadata) and messages, and writes them to a new rosbag2 bag
(MCAP storage, metadata version 9) with rosbags. ROS-free.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
import struct

from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import get_typestore, Stores
from rosbags.typesys.msg import get_types_from_msg

from ur10_analysis.errors import SalvageError

MCAP_MAGIC = b'\x89MCAP0\r\n'
_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 0x03, 0x04, 0x05, 0x06
_OP_FOOTER, _OP_DATA_END = 0x02, 0x0F


@dataclass(frozen=True)
class McapSchema:
    """An MCAP schema record: a message type and its definition text."""

    id: int
    name: str
    encoding: str
    data: bytes


@dataclass(frozen=True)
class McapChannel:
    """An MCAP channel record: a topic and its metadata (``offered_qos_profiles``)."""

    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str]


@dataclass
class ScanResult:
    """What :func:`scan_mcap` could read from one MCAP file.

    Attributes:
        schemas: by schema id.
        channels: by channel id, in order of appearance.
        messages: ``(channel_id, log_time_ns, data)`` in file order.
        complete: True when the file ended with a footer (it was not truncated).
        bytes_read: offset of the end of the last complete record.
        bytes_total: file size.
    """

    schemas: dict[int, McapSchema] = field(default_factory=dict)
    channels: dict[int, McapChannel] = field(default_factory=dict)
    messages: list[tuple[int, int, bytes]] = field(default_factory=list)
    complete: bool = False
    bytes_read: int = 0
    bytes_total: int = 0


class _Cursor:
    """Little-endian field reader over a bytes buffer; raises IndexError past its end."""

    def __init__(self, buf: bytes | memoryview, pos: int = 0) -> None:
        self.buf = memoryview(buf)
        self.pos = pos

    def take(self, n: int) -> memoryview:
        if n < 0 or self.pos + n > len(self.buf):
            raise IndexError('truncated')
        out = self.buf[self.pos:self.pos + n]
        self.pos += n
        return out

    def u16(self) -> int:
        return int(struct.unpack_from('<H', self.take(2))[0])

    def u32(self) -> int:
        return int(struct.unpack_from('<I', self.take(4))[0])

    def u64(self) -> int:
        return int(struct.unpack_from('<Q', self.take(8))[0])

    def string(self) -> str:
        return bytes(self.take(self.u32())).decode('utf-8')

    def string_map(self) -> dict[str, str]:
        end = self.u32() + self.pos
        out: dict[str, str] = {}
        while self.pos < end:
            key = self.string()
            out[key] = self.string()
        return out


def _decompress(data: bytes, compression: str, size: int) -> bytes:
    if compression == '':
        return data
    if compression == 'zstd':
        try:
            from compression import zstd  # type: ignore[import-not-found]
        except ImportError:
            from backports import zstd  # type: ignore[no-redef]
        return bytes(zstd.decompress(data))
    if compression == 'lz4':
        from lz4.frame import decompress  # type: ignore[import-untyped]
        return bytes(decompress(data))
    raise SalvageError(f'unsupported MCAP chunk compression {compression!r}')


def _scan_records(buf: memoryview, result: ScanResult, top_level: bool) -> int:
    """Parse records from ``buf``; return the offset after the last complete one."""
    cur = _Cursor(buf)
    good = 0
    while cur.pos < len(buf):
        try:
            op = cur.take(1)[0]
            length = cur.u64()
            body = cur.take(length)
        except IndexError:
            # A cut record: an uncompressed chunk still holds complete messages.
            if top_level and good + 9 < len(buf) and buf[good] == _OP_CHUNK:
                _scan_partial_chunk(buf[good + 9:], result)
            break
        rec = _Cursor(body)
        try:
            if op == _OP_SCHEMA:
                sid = rec.u16()
                result.schemas[sid] = McapSchema(sid, rec.string(), rec.string(),
                                                 bytes(rec.take(rec.u32())))
            elif op == _OP_CHANNEL:
                cid = rec.u16()
                result.channels.setdefault(cid, McapChannel(
                    cid, rec.u16(), rec.string(), rec.string(), rec.string_map()))
            elif op == _OP_MESSAGE:
                cid, _seq, log_time = rec.u16(), rec.u32(), rec.u64()
                rec.u64()  # publish time
                result.messages.append((cid, log_time, bytes(body[rec.pos:])))
            elif op == _OP_CHUNK and top_level:
                rec.u64(), rec.u64()  # start / end time
                size, _crc = rec.u64(), rec.u32()
                compression = rec.string()
                data = bytes(rec.take(rec.u64()))
                _scan_records(memoryview(_decompress(data, compression, size)), result, False)
            elif op == _OP_FOOTER:
                result.complete = True
                good = cur.pos + len(MCAP_MAGIC)  # the closing magic follows the footer
                break
        except (IndexError, UnicodeDecodeError) as err:
            raise SalvageError(f'corrupt MCAP record (opcode {op:#x}) at offset {good}') from err
        good = cur.pos
    return good


def _scan_partial_chunk(body: memoryview, result: ScanResult) -> None:
    """Read the complete records of a chunk whose record was cut (uncompressed only)."""
    cur = _Cursor(body)
    try:
        cur.u64(), cur.u64(), cur.u64(), cur.u32()
        compression = cur.string()
        declared = cur.u64()
    except IndexError:
        return
    if compression != '':
        return
    available = body[cur.pos:cur.pos + declared]
    _scan_records(available, result, False)


def scan_mcap(path: str | Path) -> ScanResult:
    """Read every complete schema, channel and message record of a (possibly cut) MCAP file.

    Args:
        path: the ``.mcap`` file.

    Returns:
        The records found; ``complete`` tells whether the file was intact.

    Raises:
        SalvageError: not an MCAP file, or a record is corrupt (not merely cut off).
    """
    data = Path(path).read_bytes()
    if not data.startswith(MCAP_MAGIC):
        raise SalvageError(f'{path} is not an MCAP file (bad magic)')
    result = ScanResult(bytes_total=len(data))
    body = memoryview(data)[len(MCAP_MAGIC):]
    result.bytes_read = len(MCAP_MAGIC) + _scan_records(body, result, True)
    return result


@dataclass(frozen=True)
class SalvageReport:
    """Outcome of :func:`salvage_bag`.

    Attributes:
        output: the new bag folder.
        counts: messages per topic written to it.
        first_ns, last_ns: log-time range of the salvaged messages (ns; 0 when empty).
        source_complete: True when every source file was intact.
        bytes_lost: bytes of the source files that could not be read (a cut record).
    """

    output: Path
    counts: dict[str, int]
    first_ns: int
    last_ns: int
    source_complete: bool
    bytes_lost: int


def _rihs01(msgtype: str, msgdef: str) -> str:
    """Type hash of ``msgtype``: from the Jazzy typestore, else from its stored definition."""
    store = get_typestore(Stores.ROS2_JAZZY)
    if msgtype not in store.fielddefs:
        store.register(get_types_from_msg(msgdef, msgtype))
    return str(store.hash_rihs01(msgtype))


def salvage_bag(source: str | Path, output: str | Path | None = None) -> SalvageReport:
    """Write a valid rosbag2 bag from what is readable in a damaged (or intact) bag.

    Args:
        source: a bag folder (its ``*.mcap`` files are read in name order) or one ``.mcap``.
        output: the new bag folder (must not exist); default ``<source>_salvaged``.

    Returns:
        A :class:`SalvageReport`.

    Raises:
        SalvageError: no MCAP file, output exists, or nothing readable.
    """
    src = Path(source)
    files = sorted(src.glob('*.mcap')) if src.is_dir() else [src]
    if not files or not all(f.is_file() for f in files):
        raise SalvageError(f'no MCAP file in {src}')
    out = Path(output) if output is not None else src.with_name(src.stem + '_salvaged')
    if out.exists():
        raise SalvageError(f'output {out} exists already')
    scans = [scan_mcap(f) for f in files]
    if not any(s.channels for s in scans):
        raise SalvageError(f'no channel record readable in {src}')
    writer = Writer(out, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    counts: dict[str, int] = {}
    first, last = 2**63 - 1, 0
    try:
        conns: dict[tuple[str, str], object] = {}
        for scan in scans:
            local = {}
            for cid, ch in scan.channels.items():
                schema = scan.schemas.get(ch.schema_id)
                if schema is None:
                    continue
                key = (ch.topic, schema.name)
                if key not in conns:
                    msgdef = schema.data.decode('utf-8')
                    qos = parse_qos(ch.metadata.get('offered_qos_profiles', ''))
                    conns[key] = writer.add_connection(
                        ch.topic, schema.name, msgdef=msgdef,
                        rihs01=_rihs01(schema.name, msgdef),
                        serialization_format=ch.message_encoding, offered_qos_profiles=qos)
                    counts[ch.topic] = 0
                local[cid] = (conns[key], ch.topic)
            for cid, log_time, data in scan.messages:
                if cid not in local:
                    continue
                conn, topic = local[cid]
                writer.write(conn, log_time, data)  # type: ignore[arg-type]
                counts[topic] += 1
                first, last = min(first, log_time), max(last, log_time)
    finally:
        writer.close()  # never abort(): what was copied stays valid
    return SalvageReport(out, counts, first if last else 0, last,
                         all(s.complete for s in scans),
                         sum(s.bytes_total - s.bytes_read for s in scans))
