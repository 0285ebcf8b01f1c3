"""``BagWriter``: rosbag2-compatible bag directories (``metadata.yaml`` + MCAP files) from CDR bytes.

Layout as ``ros2 bag record -s mcap`` writes it: ``<dir>/metadata.yaml`` and ``<dir>/<dir name>_<i>.mcap``
(``_0``, then ``_1``, ``_2``... on each split). Each MCAP file has the ``ros2`` profile, one ``ros2msg``
schema per type holding the full message definition, one ``cdr`` channel per topic whose metadata
holds ``offered_qos_profiles`` (rosbag2's YAML string) and ``topic_type_hash`` (the RIHS01 hash from
the type's ``.json`` description, when installed), chunk compression (zstd, lz4 or none; rosbag2 with
MCAP compresses chunks inside the file, so metadata.yaml's compression_format/mode stay empty) and,
at close, a ``rosbag2`` metadata record holding the serialized metadata, as rosbag2's MCAP plugin does.

The writer never serializes: callers hand it serialized CDR bytes (a raw rclpy subscription gives
them) and times in nanoseconds.

Crash safety:
- ``metadata.yaml`` is written (atomically) at open, when a topic is added, at every split, whenever
  :meth:`update_metadata` is called and at close, so even a SIGKILLed bag lists its files and topics;
  the counts it holds are those of messages already on disk.
- MCAP chunks go straight to the OS (an unbuffered file) as they fill, so after a SIGKILL every
  finished chunk reads (:mod:`palpation_ros.bags.reader` tolerates the missing summary and footer).
- A write that fails (a full disk, a quota, an I/O error: any ``OSError``) stops the bag at once:
  the file is cut back to the end of its last complete chunk (no half record, and the space the rest
  took is free again), closed without a summary, and metadata.yaml rewritten with what is left, which
  then counts exactly what a reader finds; the call raises :class:`BagWriteFailed`, every later one
  ValueError (closed).
  Going on would not do: mcap's writer retries a chunk it failed to write after the half it wrote.
"""
from __future__ import annotations

import errno
import os
import shutil
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.writer import CompressionType, Writer as McapWriter

from palpation_ros import __version__
from palpation_ros.bags import metadata as meta
from palpation_ros.bags.msgdefs import message_definition, normalize_type_name, type_description_hash
from palpation_ros.bags.qos import dump_profiles

LIBRARY = f"palpation_ros {__version__}"
COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE,
                "": CompressionType.NONE}
DEFAULT_CHUNK_SIZE = 1024 * 1024
MIN_SPLIT_SIZE = 1024  # rosbag2's MCAP plugin: get_minimum_split_file_size()


class BagWriteFailed(OSError):
    """A bag could not be written, and its writer stopped (the module docstring says how). ``errno``:
    the failed write's; ``free_bytes``: what was free on the bag's file system just after it (None if
    that could not be read either)."""

    def __init__(self, bag: Path, cause: OSError):
        self.bag, self.cause = bag, cause
        try:
            self.free_bytes: int | None = shutil.disk_usage(bag).free
        except OSError:
            self.free_bytes = None
        free = "unknown" if self.free_bytes is None else size_text(self.free_bytes)
        super().__init__(f"cannot write the bag {bag}: {cause.strerror or cause}; {free} free on its disk")
        self.errno = cause.errno

    @property
    def reason(self) -> str:
        """A few words for a screen: ``disk full``, ``quota full`` or ``write error``."""
        return {errno.ENOSPC: "disk full", errno.EDQUOT: "quota full"}.get(self.errno, "write error")


def size_text(n: float) -> str:
    """A byte count as people read it: ``512 B``, ``3.0 MiB``."""
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n} B"


class _DirectFile:
    """Unbuffered output for the MCAP writer: every record batch it writes reaches the OS at once.

    Not a RawIOBase subclass on purpose: mcap's Writer would wrap one in a BufferedWriter."""

    def __init__(self, path: Path):
        self._raw = open(path, "wb", buffering=0)
        self._pos = 0
        self.writes = 0

    def write(self, data) -> int:
        view = memoryview(data)
        while view:
            n = self._raw.write(view)
            view = view[n:]
        self._pos += len(data)
        self.writes += 1
        return len(data)

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        pass

    def fsync(self) -> None:
        os.fsync(self._raw.fileno())

    def close(self) -> None:
        self._raw.close()

    def cut(self, size: int) -> None:
        """Drop everything after the first ``size`` bytes (what a failed write left)."""
        self._raw.truncate(size)


@dataclass
class TopicRecord:
    name: str
    type: str
    offered_qos_profiles: list[dict[str, Any]]
    definition: str
    type_hash: str
    serialization_format: str = "cdr"
    message_count: int = 0
    durable_count: int = 0


@dataclass
class _File:
    path: Path
    stream: _DirectFile
    mcap: McapWriter
    channels: dict[str, int] = field(default_factory=dict)
    schemas: dict[str, int] = field(default_factory=dict)
    start_ns: int | None = None
    end_ns: int | None = None
    message_count: int = 0
    durable_count: int = 0
    durable_start_ns: int | None = None
    durable_end_ns: int | None = None
    durable_size: int = 0  # bytes of the file up to the end of its last complete chunk


class BagWriter:
    """Write a rosbag2 bag directory.

    :param path: the bag directory; created, and it must not exist already (or be empty).
    :param compression: ``zstd``, ``lz4`` or ``none`` (MCAP chunk compression).
    :param chunk_size: uncompressed bytes per MCAP chunk before it is compressed and written.
    :param max_file_size: split to a new file once the current one holds this many bytes (0: never).
    :param max_file_duration_s: split once a file spans this long in log time (0: never).
    """

    def __init__(self, path: str | os.PathLike, *, compression: str = "zstd",
                 chunk_size: int = DEFAULT_CHUNK_SIZE, max_file_size: int = 0,
                 max_file_duration_s: float = 0.0, custom_data: dict[str, str] | None = None,
                 ros_distro: str = meta.ROS_DISTRO):
        if compression not in COMPRESSIONS:
            raise ValueError(f"compression must be one of zstd, lz4, none (got {compression!r})")
        if chunk_size <= 0:
            raise ValueError(f"chunk_size must be > 0 bytes (got {chunk_size})")
        if max_file_size < 0 or max_file_duration_s < 0:
            raise ValueError("max_file_size and max_file_duration_s must be >= 0 (0 = no split)")
        if 0 < max_file_size < MIN_SPLIT_SIZE:
            raise ValueError(f"max_file_size must be 0 or at least {MIN_SPLIT_SIZE} bytes")
        self.path = Path(path)
        if self.path.exists() and (not self.path.is_dir() or any(self.path.iterdir())):
            raise FileExistsError(f"bag output {self.path} already exists and is not an empty directory")
        self.path.mkdir(parents=True, exist_ok=True)
        self.compression = compression if compression else "none"
        self.chunk_size = int(chunk_size)
        self.max_file_size = int(max_file_size)
        self.max_file_duration_ns = int(max_file_duration_s * 1e9)
        self.custom_data = dict(custom_data or {})
        self.ros_distro = ros_distro
        self.topics: dict[str, TopicRecord] = {}
        self._closed_files: list[dict[str, Any]] = []
        self._file: _File | None = None
        self._closed = False
        self.failure: BagWriteFailed | None = None  # the write that stopped the bag
        self._open_file()
        self.update_metadata()

    # -- files -------------------------------------------------------------------------------
    def _file_name(self, index: int) -> str:
        return f"{self.path.name}_{index}.mcap"

    @property
    def relative_file_paths(self) -> list[str]:
        names = [f["path"] for f in self._closed_files]
        if self._file is not None:
            names.append(self._file.path.name)
        return names

    def _open_file(self) -> None:
        path = self.path / self._file_name(len(self._closed_files))
        stream = _DirectFile(path)
        writer = McapWriter(stream, chunk_size=self.chunk_size, compression=COMPRESSIONS[self.compression])
        try:
            writer.start(profile="ros2", library=LIBRARY)
        except OSError:  # no room even for its header: no file rather than one no reader opens
            stream.close()
            path.unlink(missing_ok=True)
            raise
        self._file = _File(path=path, stream=stream, mcap=writer, durable_size=stream.tell())
        for topic in self.topics.values():
            self._register(topic)

    def _register(self, topic: TopicRecord) -> int:
        f = self._file
        assert f is not None
        if topic.type not in f.schemas:
            f.schemas[topic.type] = f.mcap.register_schema(
                name=topic.type, encoding="ros2msg", data=topic.definition.encode("utf-8"))
        channel_metadata = {"offered_qos_profiles": dump_profiles(topic.offered_qos_profiles)}
        if topic.type_hash:
            channel_metadata["topic_type_hash"] = topic.type_hash
        f.channels[topic.name] = f.mcap.register_channel(
            topic=topic.name, message_encoding=topic.serialization_format, schema_id=f.schemas[topic.type],
            metadata=channel_metadata)
        return f.channels[topic.name]

    def _file_summary(self, f: _File, durable: bool) -> dict[str, Any]:
        if durable:
            return {"path": f.path.name, "start_ns": f.durable_start_ns, "end_ns": f.durable_end_ns,
                    "message_count": f.durable_count}
        return {"path": f.path.name, "start_ns": f.start_ns, "end_ns": f.end_ns, "message_count": f.message_count}

    def _finish_file(self) -> None:
        f = self._file
        assert f is not None
        self._file = None
        self._closed_files.append(self._file_summary(f, durable=False))
        try:
            f.mcap.add_metadata("rosbag2", {"serialized_metadata": meta.dump_metadata(
                self._metadata(durable=False, current=None))})
            f.mcap.finish()
            f.stream.fsync()
        except OSError:  # not finished: it is still the open file, which the failure stops where it is whole
            self._closed_files.pop()
            self._file = f
            raise
        f.stream.close()
        for topic in self.topics.values():
            topic.durable_count = topic.message_count

    @contextmanager
    def _stop_on_failure(self):
        """Any OSError inside stops the bag where it is whole (module docstring) and raises BagWriteFailed."""
        try:
            yield
        except BagWriteFailed:
            raise
        except OSError as err:
            self.failure = BagWriteFailed(self.path, err)  # the free space before this frees any
            self._closed = True
            f, self._file = self._file, None
            if f is not None:
                self._closed_files.append(self._file_summary(f, durable=True))
                try:
                    f.stream.cut(f.durable_size)
                    f.stream.close()
                except OSError:
                    pass  # the reader still stops at the half record
            try:
                meta.write_metadata(self.path, self._metadata(durable=True, current=None))
            except OSError:
                pass  # the last metadata.yaml stays (it is replaced atomically), with its older counts
            raise self.failure from err

    def split(self) -> None:
        """Close the current file and continue in the next ``_<i>.mcap``."""
        self._check_open()
        with self._stop_on_failure():
            self._finish_file()
            self._open_file()
            self.update_metadata()

    # -- topics and messages -----------------------------------------------------------------
    def add_topic(self, name: str, type_name: str, offered_qos_profiles: list[dict[str, Any]] | None = None,
                  definition: str | None = None, type_hash: str | None = None) -> TopicRecord:
        """Declare a topic (idempotent for the same type). The definition defaults to the full
        ``ros2msg`` text found from the installed ``.msg`` files (MessageDefinitionNotFound if none)."""
        self._check_open()
        type_name = normalize_type_name(type_name)
        if name in self.topics:
            existing = self.topics[name]
            if existing.type != type_name:
                raise ValueError(f"topic {name} is already recorded as {existing.type}, not {type_name}")
            return existing
        topic = TopicRecord(
            name=name, type=type_name, offered_qos_profiles=list(offered_qos_profiles or []),
            definition=definition if definition is not None else message_definition(type_name),
            type_hash=type_hash if type_hash is not None else type_description_hash(type_name))
        self.topics[name] = topic
        with self._stop_on_failure():
            self._register(topic)
            self.update_metadata()
        return topic

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Append one serialized (CDR) message; splits first if a size or duration limit is reached."""
        self._check_open()
        record = self.topics.get(topic)
        if record is None:
            raise KeyError(f"topic {topic} was not added to the bag (call add_topic first)")
        f = self._file
        assert f is not None
        if f.message_count and (
            (self.max_file_size and f.stream.tell() >= self.max_file_size)
            or (self.max_file_duration_ns and log_time_ns - f.start_ns >= self.max_file_duration_ns)
        ):
            self.split()
            f = self._file
            assert f is not None
        writes_before = f.stream.writes
        with self._stop_on_failure():
            f.mcap.add_message(channel_id=f.channels[topic], log_time=int(log_time_ns), data=data,
                               publish_time=int(log_time_ns if publish_time_ns is None else publish_time_ns))
        record.message_count += 1
        f.message_count += 1
        f.start_ns = log_time_ns if f.start_ns is None else min(f.start_ns, log_time_ns)
        f.end_ns = log_time_ns if f.end_ns is None else max(f.end_ns, log_time_ns)
        if f.stream.writes != writes_before:  # a chunk (holding this message too) reached the file
            self._mark_durable(f)

    def _mark_durable(self, f: _File) -> None:
        for t in self.topics.values():
            t.durable_count = t.message_count
        f.durable_count, f.durable_start_ns, f.durable_end_ns = f.message_count, f.start_ns, f.end_ns
        f.durable_size = f.stream.tell()

    def flush(self) -> None:
        """Close the chunk in progress and hand it to the OS (makes everything so far survive a kill)."""
        self._check_open()
        assert self._file is not None
        with self._stop_on_failure():
            self._file.mcap.flush()
        self._mark_durable(self._file)

    # -- metadata ------------------------------------------------------------------------------
    def _metadata(self, durable: bool, current: _File | None) -> dict[str, Any]:
        files = list(self._closed_files)
        if current is not None:
            files.append(self._file_summary(current, durable))
        topics = [
            {"name": t.name, "type": t.type, "serialization_format": t.serialization_format,
             "offered_qos_profiles": t.offered_qos_profiles, "type_description_hash": t.type_hash,
             "message_count": t.durable_count if durable else t.message_count}
            for t in self.topics.values()
        ]
        return meta.build_metadata(relative_file_paths=[f["path"] for f in files], files=files, topics=topics,
                                   custom_data=self.custom_data, ros_distro=self.ros_distro)

    def update_metadata(self) -> None:
        """Rewrite metadata.yaml with the files so far and the counts of messages already on disk."""
        self._check_open()
        with self._stop_on_failure():
            meta.write_metadata(self.path, self._metadata(durable=True, current=self._file))

    @property
    def message_count(self) -> int:
        return sum(t.message_count for t in self.topics.values())

    def _check_open(self) -> None:
        if self.failure is not None:
            raise ValueError(f"bag {self.path} stopped after a failed write ({self.failure})")
        if self._closed:
            raise ValueError(f"bag {self.path} is closed")

    def close(self) -> None:
        """Finish the current file (last chunk, summary, footer) and write the final metadata.yaml."""
        if self._closed:
            return
        with self._stop_on_failure():
            self._finish_file()
            self._closed = True
            meta.write_metadata(self.path, self._metadata(durable=False, current=None))

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
