"""The tool positions and tactile normal forces of a bag, read fast.

A demonstration bag holds some 600 000 messages of which the dataset needs one in six (the pose and
the taxels). For an MCAP file with a summary, the chunk index and the per-chunk message indexes say
where each wanted message sits in its decompressed chunk, so only those records are parsed, and
their CDR is read with ``struct`` / ``numpy`` (PoseStamped: the header, then seven float64 at the next
8-byte boundary; Float32MultiArray: the layout, then the float32 data). Files without a summary (a
crash-truncated recording) go through :class:`~palpation_ros.bags.reader.BagReader` and the generic
decoder instead, so the fast path changes no result, only the time.
"""
from __future__ import annotations

import io
import struct
from pathlib import Path

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.records import MessageIndex
from mcap.stream_reader import get_chunk_data_stream

from palpation_ros.bags.reader import BagReader

_RECORD = struct.Struct("<BQ")         # opcode, length
_MESSAGE = struct.Struct("<HIQQ")      # channel id, sequence, log time, publish time
CDR_HEADER = 4                         # encapsulation kind and options
TACTILE_CHANNELS = 3                   # normal, shear_x, shear_y when a message has no layout


def _align(offset: int, size: int) -> int:
    """CDR aligns to the value's size, counted from the end of the encapsulation header."""
    return offset + (-(offset - CDR_HEADER)) % size


def pose_sample(data: bytes) -> tuple[float, float, float, float]:
    """(header stamp s, x, y, z) of a CDR geometry_msgs/PoseStamped."""
    sec, nanosec, length = struct.unpack_from("<iII", data, CDR_HEADER)
    offset = _align(CDR_HEADER + 12 + length, 8)
    x, y, z = struct.unpack_from("<3d", data, offset)
    return sec + nanosec * 1e-9, x, y, z


def mean_normal(data: bytes) -> float:
    """Mean of the first channel (the normal force) of a CDR std_msgs/Float32MultiArray whose last
    layout dimension is the channel (3 when it has no layout)."""
    (count,) = struct.unpack_from("<I", data, CDR_HEADER)
    offset = CDR_HEADER + 4
    channels = TACTILE_CHANNELS
    for _ in range(count):
        (length,) = struct.unpack_from("<I", data, offset)
        offset = _align(offset + 4 + length, 4)
        channels, _stride = struct.unpack_from("<II", data, offset)
        offset += 8
    offset += 4  # data_offset
    (n,) = struct.unpack_from("<I", data, offset)
    values = np.frombuffer(data, dtype="<f4", count=n, offset=offset + 4)
    if channels < 1 or n == 0 or n % channels:
        raise ValueError(f"a tactile message has {n} values, not a multiple of its {channels} channels")
    return float(values.reshape(-1, channels)[:, 0].mean())


def _indexed(path: Path, topics: set[str]):
    """(topic, log time ns, CDR bytes) of the wanted topics in a complete MCAP file, chunk by chunk;
    None when the file has no usable summary and message indexes."""
    from mcap.reader import SeekingReader
    from mcap.records import Chunk

    with open(path, "rb") as f:
        try:
            summary = SeekingReader(f).get_summary()
        except Exception:  # noqa: BLE001 - no summary: the caller falls back to the generic reader
            return None
        if summary is None or not summary.chunk_indexes:
            return None
        wanted = {cid: ch.topic for cid, ch in summary.channels.items() if ch.topic in topics}
        out = []
        for ci in summary.chunk_indexes:
            offsets = {cid: off for cid, off in ci.message_index_offsets.items() if cid in wanted}
            if not offsets and ci.message_index_offsets:
                continue
            if not ci.message_index_offsets:
                return None
            positions = []
            for cid, offset in offsets.items():
                f.seek(offset)
                _, length = _RECORD.unpack(f.read(_RECORD.size))
                index = MessageIndex.read(ReadDataStream(io.BytesIO(f.read(length))))
                positions += [p for _, p in index.records]
            f.seek(ci.chunk_start_offset + _RECORD.size)
            chunk = Chunk.read(ReadDataStream(io.BytesIO(f.read(ci.chunk_length - _RECORD.size))))
            stream, _ = get_chunk_data_stream(chunk, validate_crc=True)
            data = stream.read(chunk.uncompressed_size)
            for position in positions:
                _, length = _RECORD.unpack_from(data, position)
                cid, _seq, log_time, _pub = _MESSAGE.unpack_from(data, position + _RECORD.size)
                start = position + _RECORD.size + _MESSAGE.size
                out.append((wanted[cid], log_time, data[start:position + _RECORD.size + length]))
        return out


def read_samples(reader: BagReader, pose_topic: str, tactile_topic: str) -> tuple[np.ndarray, np.ndarray]:
    """(poses (N, 4): stamp s, x, y, z world m; contact (M, 2): log time s, mean normal force N) of
    an open bag. ValueError naming the file for a corrupt chunk or message."""
    path = reader.path
    poses, contact = [], []
    records = None
    if not reader.truncated_files:
        records = []
        for scan in reader.scans:
            try:
                part = _indexed(scan.path, {pose_topic, tactile_topic})
            except Exception as err:  # noqa: BLE001 - zstd, lz4, CRC and struct errors have their own types
                raise ValueError(f"{scan.path}: corrupt MCAP chunk ({type(err).__name__}: {err})") from None
            if part is None:
                records = None
                break
            records += part
    if records is None:
        records = [(m.topic, m.log_time_ns, m.data) for m in reader.messages(topics=[pose_topic, tactile_topic])]
    for topic, log_time_ns, data in records:
        try:
            if topic == pose_topic:
                poses.append(pose_sample(data))
            else:
                # Float32MultiArray has no header: the log time is the sample time.
                contact.append((log_time_ns * 1e-9, mean_normal(data)))
        except struct.error:
            raise ValueError(f"{path}: a message on {topic} is too short for its type") from None
    return np.array(poses).reshape(-1, 4), np.array(contact).reshape(-1, 2)
