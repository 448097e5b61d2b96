"""BagRecorder + salvage without ROS: flushed data survives a cut file, at any cut point."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores

from ur10_analysis.bag_writer import BagRecorder, make_qos
from ur10_analysis.errors import BagWriteError, SalvageError
from ur10_analysis.salvage import salvage_bag, scan_mcap

TS = get_typestore(Stores.ROS2_JAZZY)
F64 = TS.types['std_msgs/msg/Float64MultiArray']
Layout = TS.types['std_msgs/msg/MultiArrayLayout']
QOS = [make_qos(3, 0, 1, 1, 2**63 - 1, 2**63 - 1, 1, 2**63 - 1)]


def _record(path, n_chunks=3, per_chunk=100, close=False):
    rec = BagRecorder(path)
    rec.open()
    rec.add_topic('/cmd', 'std_msgs/msg/Float64MultiArray', QOS)
    sizes = []
    k = 0
    for _ in range(n_chunks):
        for _ in range(per_chunk):
            msg = F64(layout=Layout(dim=[], data_offset=0), data=np.full(6, float(k)))
            data = TS.serialize_cdr(msg, 'std_msgs/msg/Float64MultiArray')
            rec.write('/cmd', 1_000_000_000 + k * 1_000_000, data)
            k += 1
        rec.flush()
        sizes.append((path / f'{path.name}.mcap').stat().st_size)
    if close:
        rec.close()
    return rec, sizes


def _values(bag):
    with AnyReader([bag], default_typestore=TS) as reader:
        out = [int(reader.deserialize(raw, c.msgtype).data[0])
               for c, _, raw in reader.messages()]
        qos = reader.connections[0].ext.offered_qos_profiles
    return out, qos


def test_flush_puts_every_message_on_disk(tmp_path):
    bag = tmp_path / 'b'
    _rec, sizes = _record(bag)
    assert sizes[0] < sizes[1] < sizes[2]
    scan = scan_mcap(bag / 'b.mcap')
    assert not scan.complete
    assert len(scan.messages) == 300
    assert scan.bytes_read == scan.bytes_total


@pytest.mark.parametrize('cut', ['chunk_end', 'mid_chunk', 'few_bytes'])
def test_salvage_truncated(tmp_path, cut):
    bag = tmp_path / 'b'
    _rec, sizes = _record(bag)
    mcap = bag / 'b.mcap'
    data = mcap.read_bytes()
    length = {'chunk_end': sizes[1], 'mid_chunk': (sizes[1] + sizes[2]) // 2,
              'few_bytes': sizes[1] + 5}[cut]
    mcap.write_bytes(data[:length])
    rep = salvage_bag(bag, tmp_path / 'out')
    assert (tmp_path / 'out' / 'metadata.yaml').is_file()
    values, qos = _values(tmp_path / 'out')
    assert values == list(range(len(values)))
    if cut == 'mid_chunk':  # the complete messages of the cut chunk are recovered too
        assert 200 < len(values) < 300
    else:
        assert len(values) == 200
    assert rep.counts == {'/cmd': len(values)}
    assert not rep.source_complete
    assert qos[0].durability.name == 'TRANSIENT_LOCAL'


def test_salvage_of_intact_bag_copies_it(tmp_path):
    bag = tmp_path / 'b'
    _record(bag, close=True)
    rep = salvage_bag(bag)
    assert rep.source_complete and rep.bytes_lost == 0
    assert _values(tmp_path / 'b_salvaged')[0] == list(range(300))


def test_salvage_errors(tmp_path):
    (tmp_path / 'x').mkdir()
    with pytest.raises(SalvageError):
        salvage_bag(tmp_path / 'x')
    (tmp_path / 'x' / 'x.mcap').write_bytes(b'not an mcap file')
    with pytest.raises(SalvageError):
        salvage_bag(tmp_path / 'x')


def test_recorder_refuses_non_empty_folder(tmp_path):
    (tmp_path / 'b').mkdir()
    BagRecorder(tmp_path / 'b')  # empty: fine
    (tmp_path / 'b' / 'f').write_text('x')
    with pytest.raises(BagWriteError):
        BagRecorder(tmp_path / 'b')
    shutil.rmtree(tmp_path / 'b')
