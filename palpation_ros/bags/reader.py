"""Read rosbag2 MCAP bags (a bag directory or one ``.mcap`` file), crash-truncated files included.

- :class:`BagReader` iterates :class:`BagMessage` (topic, type, log time, raw CDR bytes, and the
  decoded message when asked, through mcap-ros2-support) in log-time order across split files.
  Asked for some topics of a file with a summary, it parses only their records, found through the
  message indexes: a demonstration bag's pose and taxels are one message in six.
- A file whose summary or footer is missing (the writer was killed) is read linearly up to its last
  complete record: every finished chunk is returned and the file is reported as truncated.
- A file that is not MCAP, or whose content is corrupt, raises ValueError naming the file.
- :func:`info` summarises a bag: topics (name, type, count, rate), start, end, duration, files, size.
"""
from __future__ import annotations

import heapq
import io
import re
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Iterator, NamedTuple

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, ChunkIndex, Footer, Header, Message, MessageIndex, Schema
from mcap.stream_reader import breakup_chunk, get_chunk_data_stream

from palpation_ros.bags.metadata import METADATA_FILENAME, read_metadata
from palpation_ros.bags.qos import parse_profiles

MAGIC = b"\x89MCAP0\r\n"
_RECORD_HEADER = struct.Struct("<BQ")


class BagMessage(NamedTuple):
    topic: str
    type: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes
    decoded: Any = None


@dataclass
class TopicInfo:
    name: str
    type: str
    serialization_format: str
    offered_qos_profiles: list[dict[str, Any]]
    definition: str
    type_hash: str = ""


@dataclass
class FileScan:
    """What one MCAP file holds, from its summary or, when it has none, from a linear scan."""
    path: Path
    size_bytes: int
    complete: bool
    problem: str = ""  # why the file is not complete (truncated / corrupt record at offset ...)
    profile: str = ""
    library: str = ""
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    counts: dict[int, int] = field(default_factory=dict)
    first_ns: dict[int, int] = field(default_factory=dict)
    last_ns: dict[int, int] = field(default_factory=dict)
    compression: set[str] = field(default_factory=set)
    chunk_indexes: list[ChunkIndex] = field(default_factory=list)  # none when scanned linearly or unchunked

    @property
    def truncated(self) -> bool:
        return not self.complete

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())


def _check_magic(path: Path) -> int:
    if not path.is_file():
        raise FileNotFoundError(f"bag file {path} does not exist")
    size = path.stat().st_size
    with open(path, "rb") as f:
        head = f.read(len(MAGIC))
    if head != MAGIC:
        raise ValueError(f"{path}: not an MCAP file (its first bytes are {head[:8]!r}, not the MCAP magic)")
    return size


def _parse(record_type, body: bytes):
    return record_type.read(ReadDataStream(io.BytesIO(body)))


def _linear_records(path: Path, size: int, scan: FileScan) -> Iterator[tuple[int, Any]]:
    """Yield (opcode, record) for Schema, Channel and Message records (chunks opened) in file order,
    stopping cleanly at the footer or at the first incomplete or unreadable record."""
    with open(path, "rb") as f:
        pos = f.seek(len(MAGIC))
        while True:
            header = f.read(_RECORD_HEADER.size)
            if len(header) < _RECORD_HEADER.size:
                scan.complete = False
                scan.problem = f"truncated at byte {pos} of {size}: no footer (the writer did not finish)"
                return
            opcode, length = _RECORD_HEADER.unpack(header)
            if pos + _RECORD_HEADER.size + length > size:
                scan.complete = False
                scan.problem = (f"truncated at byte {pos} of {size}: record {opcode:#04x} of {length} bytes is "
                                "incomplete (the writer did not finish)")
                return
            body = f.read(length)
            try:
                if opcode == Opcode.HEADER:
                    header_record = _parse(Header, body)
                    scan.profile, scan.library = header_record.profile, header_record.library
                elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE):
                    record = Message.read(ReadDataStream(io.BytesIO(body)), length) if opcode == Opcode.MESSAGE \
                        else _parse(Schema if opcode == Opcode.SCHEMA else Channel, body)
                    yield opcode, record
                elif opcode == Opcode.CHUNK:
                    chunk = _parse(Chunk, body)
                    scan.compression.add(chunk.compression or "none")
                    records = breakup_chunk(chunk, validate_crc=True)
                    for record in records:
                        yield {Schema: Opcode.SCHEMA, Channel: Opcode.CHANNEL, Message: Opcode.MESSAGE}[type(record)], record
                elif opcode == Opcode.FOOTER:
                    _parse(Footer, body)
                    scan.complete = True
                    return
            except (McapError, ValueError, struct.error, EOFError, KeyError, RuntimeError) as err:
                raise ValueError(f"{path}: corrupt MCAP record {opcode:#04x} at byte {pos}: {err}") from None
            except Exception as err:  # zstd / lz4 decompression errors have their own types
                raise ValueError(f"{path}: corrupt MCAP record {opcode:#04x} at byte {pos}: "
                                 f"{type(err).__name__}: {err}") from None
            pos += _RECORD_HEADER.size + length


def _read_summary(f) -> Any:
    """The file's summary, or None when the file has no complete footer/summary."""
    f.seek(-len(MAGIC), io.SEEK_END)
    if f.read(len(MAGIC)) != MAGIC:
        return None
    f.seek(0)  # SeekingReader checks the leading magic where the stream stands
    try:
        summary = SeekingReader(f, validate_crcs=True).get_summary()
    except (McapError, ValueError, struct.error, EOFError):
        return None
    return summary


def scan_file(path: str | Path, timing: bool = True) -> FileScan:
    """Summarise one MCAP file: schemas, channels, per-channel counts and first/last log times."""
    path = Path(path)
    size = _check_magic(path)
    scan = FileScan(path=path, size_bytes=size, complete=False)
    with open(path, "rb") as f:
        summary = _read_summary(f)
        if summary is not None and summary.statistics is not None:
            f.seek(0)
            header = SeekingReader(f).get_header()
            scan.profile, scan.library = header.profile, header.library
            scan.complete = True
            scan.schemas = dict(summary.schemas)
            scan.channels = dict(summary.channels)
            scan.counts = dict(summary.statistics.channel_message_counts)
            scan.compression = {ci.compression or "none" for ci in summary.chunk_indexes}
            scan.chunk_indexes = list(summary.chunk_indexes)
            if timing:
                _times_from_message_indexes(f, summary, scan)
            return scan
    for opcode, record in _linear_records(path, size, scan):
        if opcode == Opcode.SCHEMA:
            scan.schemas[record.id] = record
        elif opcode == Opcode.CHANNEL:
            scan.channels[record.id] = record
        else:
            cid, t = record.channel_id, record.log_time
            scan.counts[cid] = scan.counts.get(cid, 0) + 1
            scan.first_ns[cid] = min(scan.first_ns.get(cid, t), t)
            scan.last_ns[cid] = max(scan.last_ns.get(cid, t), t)
    return scan


def _message_index(f, offset: int) -> MessageIndex | None:
    """The message index record at ``offset``; None when another record is there."""
    f.seek(offset)
    opcode, length = _RECORD_HEADER.unpack(f.read(_RECORD_HEADER.size))
    if opcode != Opcode.MESSAGE_INDEX:
        return None
    return MessageIndex.read(ReadDataStream(io.BytesIO(f.read(length))))


def _times_from_message_indexes(f, summary, scan: FileScan) -> None:
    """Per-channel first/last log time from the message index records (no chunk is decompressed)."""
    missing = False
    for ci in summary.chunk_indexes:
        if not ci.message_index_offsets:
            missing = True
            break
        for cid, offset in ci.message_index_offsets.items():
            index = _message_index(f, offset)
            if index is None:
                missing = True
                break
            if index.records:
                times = [t for t, _ in index.records]
                scan.first_ns[cid] = min(scan.first_ns.get(cid, times[0]), min(times))
                scan.last_ns[cid] = max(scan.last_ns.get(cid, times[0]), max(times))
    if missing:  # fall back to reading the messages
        scan.first_ns.clear()
        scan.last_ns.clear()
        f.seek(0)
        for _schema, channel, message in SeekingReader(f).iter_messages():
            cid, t = channel.id, message.log_time
            scan.first_ns[cid] = min(scan.first_ns.get(cid, t), t)
            scan.last_ns[cid] = max(scan.last_ns.get(cid, t), t)


def _chunk_messages(f, ci: ChunkIndex, channels: set[int] | None) -> list[tuple[int, Message]]:
    """(position, message) of one chunk's messages on ``channels`` (None: all), in file order. With
    message indexes only the wanted records are parsed; the chunk's CRC is checked either way."""
    f.seek(ci.chunk_start_offset + _RECORD_HEADER.size)
    chunk = Chunk.read(ReadDataStream(f))
    if channels is None or not ci.message_index_offsets:
        return [(i, r) for i, r in enumerate(breakup_chunk(chunk, validate_crc=True))
                if isinstance(r, Message) and (channels is None or r.channel_id in channels)]
    positions = []
    for cid in channels & ci.message_index_offsets.keys():
        message_index = _message_index(f, ci.message_index_offsets[cid])
        if message_index is None:
            raise ValueError(f"no message index at byte {ci.message_index_offsets[cid]}")
        positions += [position for _t, position in message_index.records]
    records, _ = get_chunk_data_stream(chunk, validate_crc=True)
    buffer = io.BytesIO(records.read(chunk.uncompressed_size))
    stream = ReadDataStream(buffer)
    out = []
    for position in sorted(positions):
        buffer.seek(position)
        opcode, length = stream.read1(), stream.read8()
        if opcode != Opcode.MESSAGE:
            raise ValueError(f"the message index points at record {opcode:#04x}, not a message")
        out.append((position, Message.read(stream, length)))
    return out


_SPLIT_INDEX = re.compile(r"_(\d+)\.mcap$")


def bag_files(path: str | Path) -> list[Path]:
    """The MCAP files of a bag: metadata.yaml's relative_file_paths, plus any ``*.mcap`` beside them
    it does not list (a writer killed between creating a split file and rewriting the metadata)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"bag {path} does not exist")
    if path.is_file():
        if path.name == METADATA_FILENAME:
            return bag_files(path.parent)
        return [path]
    listed: list[Path] = []
    metadata = read_metadata(path)
    if metadata is not None:
        if metadata.get("storage_identifier", "mcap") != "mcap":
            raise ValueError(f"{path}: storage {metadata.get('storage_identifier')!r} is not supported (only mcap)")
        for rel in metadata.get("relative_file_paths") or []:
            candidate = path / Path(rel).name
            if not candidate.is_file():
                raise FileNotFoundError(f"{path}: metadata.yaml lists {rel}, which does not exist")
            listed.append(candidate)
    extra = [p for p in path.glob("*.mcap") if p not in listed]

    def order(p: Path) -> tuple[int, str]:
        m = _SPLIT_INDEX.search(p.name)
        return (int(m.group(1)) if m else 1 << 30, p.name)

    files = listed + sorted(extra, key=order)
    if not files:
        raise FileNotFoundError(f"{path}: no metadata.yaml file list and no .mcap files (not a bag)")
    return files


class BagReader:
    """Read a rosbag2 MCAP bag directory (or a single ``.mcap``)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.files = bag_files(self.path)
        self.metadata = read_metadata(self.path) if self.path.is_dir() else None
        self.scans = [scan_file(p, timing=False) for p in self.files]
        self._decoders: dict[tuple | None, Any] = {}

    @property
    def truncated_files(self) -> dict[str, str]:
        return {str(s.path): s.problem for s in self.scans if s.truncated}

    def topics(self) -> dict[str, TopicInfo]:
        out: dict[str, TopicInfo] = {}
        for scan in self.scans:
            for channel in scan.channels.values():
                if channel.topic in out:
                    continue
                schema = scan.schemas.get(channel.schema_id)
                out[channel.topic] = TopicInfo(
                    name=channel.topic, type=schema.name if schema else "",
                    serialization_format=channel.message_encoding,
                    offered_qos_profiles=parse_profiles(channel.metadata.get("offered_qos_profiles", "")),
                    definition=schema.data.decode("utf-8", "replace") if schema else "",
                    type_hash=channel.metadata.get("topic_type_hash", ""))
        return out

    def message_counts(self) -> dict[str, int]:
        """Messages per topic over every file (a truncated file's up to its last finished chunk)."""
        counts: dict[str, int] = {}
        for scan in self.scans:
            for cid, channel in scan.channels.items():
                counts[channel.topic] = counts.get(channel.topic, 0) + scan.counts.get(cid, 0)
        return counts

    def start_ns(self) -> int | None:
        """The first message's log time (ns), None for a bag without messages."""
        messages = self.messages()
        try:
            return next(messages).log_time_ns
        except StopIteration:
            return None
        finally:
            messages.close()

    def _file_messages(self, index: int, topics: set[str] | None, start_ns: int | None
                       ) -> Iterator[tuple[int, int, Schema | None, Channel, Message]]:
        scan = self.scans[index]
        if scan.chunk_indexes:
            yield from self._indexed_messages(index, topics, start_ns)
            return
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        pending: list[tuple[int, int, Schema | None, Channel, Message]] = []
        for opcode, record in _linear_records(scan.path, scan.size_bytes, FileScan(scan.path, scan.size_bytes, False)):
            if opcode == Opcode.SCHEMA:
                schemas[record.id] = record
            elif opcode == Opcode.CHANNEL:
                channels[record.id] = record
            else:
                channel = channels.get(record.channel_id)
                if channel is None:
                    raise ValueError(f"{scan.path}: message on unknown channel {record.channel_id}")
                if topics is not None and channel.topic not in topics:
                    continue
                if start_ns is not None and record.log_time < start_ns:
                    continue
                pending.append((record.log_time, index, schemas.get(channel.schema_id), channel, record))
        # A linear scan has file order; sort it (finished chunks are all in memory by now).
        pending.sort(key=lambda item: item[0])
        yield from pending

    def _indexed_messages(self, index: int, topics: set[str] | None, start_ns: int | None
                          ) -> Iterator[tuple[int, int, Schema | None, Channel, Message]]:
        """A file with a summary, chunk by chunk in log-time order: a chunk is opened once its first
        log time is the earliest still to come, so chunks that overlap in time interleave right."""
        scan = self.scans[index]
        wanted = None if topics is None else {cid for cid, ch in scan.channels.items() if ch.topic in topics}
        chunks = [ci for ci in scan.chunk_indexes
                  if (start_ns is None or ci.message_end_time >= start_ns)
                  and (wanted is None or not ci.message_index_offsets or wanted & ci.message_index_offsets.keys())]
        # (log time, chunk offset, position in the chunk, item): position -1 is the chunk itself,
        # opened before its first message; the keys are unique, so items are never compared.
        queue = [(ci.message_start_time, ci.chunk_start_offset, -1, ci) for ci in chunks]
        heapq.heapify(queue)
        with open(scan.path, "rb") as f:
            while queue:
                _t, offset, position, item = heapq.heappop(queue)
                if position >= 0:
                    channel = scan.channels[item.channel_id]
                    yield item.log_time, index, scan.schemas.get(channel.schema_id), channel, item
                    continue
                try:
                    messages = _chunk_messages(f, item, wanted)
                except Exception as err:  # noqa: BLE001 - zstd, lz4, CRC and struct errors have their own types
                    raise ValueError(f"{scan.path}: corrupt MCAP chunk at byte {offset}: "
                                     f"{type(err).__name__}: {err}") from None
                for position, message in messages:
                    if start_ns is None or message.log_time >= start_ns:
                        heapq.heappush(queue, (message.log_time, offset, position, message))

    def _decode(self, index: int, schema: Schema | None, channel: Channel, message: Message) -> Any:
        # One decoder per schema text, shared by split files and channels: building one parses the
        # definition, which costs more than decoding a message.
        key = (channel.message_encoding, schema.name, schema.encoding, schema.data) if schema else None
        decoder = self._decoders.get(key)
        if decoder is None:
            from mcap_ros2.decoder import DecoderFactory

            decoder = DecoderFactory().decoder_for(channel.message_encoding, schema)
            if decoder is None:
                raise ValueError(f"{self.files[index]}: cannot decode {channel.topic} "
                                 f"({channel.message_encoding}, schema {schema.name if schema else None})")
            self._decoders[key] = decoder
        try:
            return decoder(message.data)
        except Exception as err:  # noqa: BLE001 - the CDR reader raises struct, index and unicode errors
            raise ValueError(f"{self.files[index]}: the {channel.topic} message logged at {message.log_time} ns "
                             f"does not decode as {schema.name} ({type(err).__name__}: {err})") from None

    def messages(self, topics: Iterable[str] | None = None, start_ns: int | None = None,
                 decode: bool = False) -> Iterator[BagMessage]:
        """Messages of every file in log-time order (ties keep file order)."""
        wanted = set(topics) if topics is not None else None
        streams = [self._file_messages(i, wanted, start_ns) for i in range(len(self.scans))]
        for log_time, index, schema, channel, message in heapq.merge(*streams, key=lambda item: (item[0], item[1])):
            yield BagMessage(
                topic=channel.topic, type=schema.name if schema else "", log_time_ns=log_time,
                publish_time_ns=message.publish_time, data=bytes(message.data),
                decoded=self._decode(index, schema, channel, message) if decode else None)

    def __iter__(self) -> Iterator[BagMessage]:
        return self.messages()


def read_messages(path: str | Path, topics: Iterable[str] | None = None, decode: bool = False) -> Iterator[BagMessage]:
    return BagReader(path).messages(topics=topics, decode=decode)


def info(path: str | Path) -> dict[str, Any]:
    """Summary of a bag: topics (name, type, count, rate_hz), start/end, duration, files, size, truncation."""
    path = Path(path)
    files = bag_files(path)
    scans = [scan_file(p, timing=True) for p in files]
    topics: dict[str, dict[str, Any]] = {}
    for scan in scans:
        for cid, channel in scan.channels.items():
            schema = scan.schemas.get(channel.schema_id)
            entry = topics.setdefault(channel.topic, {
                "name": channel.topic, "type": schema.name if schema else "", "count": 0,
                "serialization_format": channel.message_encoding, "first_ns": None, "last_ns": None,
                "offered_qos_profiles": parse_profiles(channel.metadata.get("offered_qos_profiles", ""))})
            entry["count"] += scan.counts.get(cid, 0)
            if cid in scan.first_ns:
                first, last = scan.first_ns[cid], scan.last_ns[cid]
                entry["first_ns"] = first if entry["first_ns"] is None else min(entry["first_ns"], first)
                entry["last_ns"] = last if entry["last_ns"] is None else max(entry["last_ns"], last)
    topic_list = []
    for entry in sorted(topics.values(), key=lambda e: e["name"]):
        span = (entry["last_ns"] - entry["first_ns"]) / 1e9 if entry["first_ns"] is not None else 0.0
        entry["rate_hz"] = (entry["count"] - 1) / span if entry["count"] >= 2 and span > 0 else 0.0
        topic_list.append(entry)
    firsts = [e["first_ns"] for e in topic_list if e["first_ns"] is not None]
    lasts = [e["last_ns"] for e in topic_list if e["last_ns"] is not None]
    start = min(firsts) if firsts else None
    end = max(lasts) if lasts else None
    size = sum(s.size_bytes for s in scans)
    if path.is_dir():
        size += sum(p.stat().st_size for p in path.iterdir() if p.is_file() and p not in files)
    return {
        "path": str(path),
        "storage": "mcap",
        "topics": topic_list,
        "message_count": sum(e["count"] for e in topic_list),
        "start_ns": start,
        "end_ns": end,
        "duration_s": (end - start) / 1e9 if start is not None else 0.0,
        "size_bytes": size,
        "compression": sorted(set().union(*(s.compression for s in scans))),
        "truncated": any(s.truncated for s in scans),
        "files": [{"path": str(s.path), "size_bytes": s.size_bytes, "message_count": s.message_count,
                   "truncated": s.truncated, "problem": s.problem, "library": s.library, "profile": s.profile}
                  for s in scans],
    }
