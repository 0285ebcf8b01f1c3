"""rosbag2 ``metadata.yaml`` (version 9, as ``ros2 bag record`` writes it on Jazzy).

Field names and order follow rosbag2_storage's YAML encoder (``rosbag2_storage/yaml.hpp``,
``convert<BagMetadata>::encode``): version, storage_identifier, duration, starting_time,
message_count, topics_with_message_count (topic_metadata: name, type, serialization_format,
offered_qos_profiles, type_description_hash; message_count), compression_format, compression_mode,
relative_file_paths, files (path, starting_time, duration, message_count), custom_data, ros_distro.
From version 9 ``offered_qos_profiles`` is a YAML sequence of profile maps (before it was a string).
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import yaml

from palpation_ros.config import FileFormatError, load_yaml

METADATA_FILENAME = "metadata.yaml"
METADATA_VERSION = 9
ROS_DISTRO = "jazzy"


def build_metadata(*, relative_file_paths: list[str], files: list[dict[str, Any]],
                   topics: list[dict[str, Any]], compression_format: str = "", compression_mode: str = "",
                   custom_data: dict[str, str] | None = None, ros_distro: str = ROS_DISTRO) -> dict[str, Any]:
    """``topics``: dicts with name, type, serialization_format, offered_qos_profiles (list of profile
    dicts), type_description_hash, message_count. ``files``: dicts with path, start_ns, end_ns,
    message_count (start_ns None for an empty file)."""
    starts = [f["start_ns"] for f in files if f.get("message_count") and f.get("start_ns") is not None]
    ends = [f["end_ns"] for f in files if f.get("message_count") and f.get("end_ns") is not None]
    start = min(starts) if starts else 0
    duration = (max(ends) - start) if ends else 0
    return {"rosbag2_bagfile_information": {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": int(duration)},
        "starting_time": {"nanoseconds_since_epoch": int(start)},
        "message_count": int(sum(t["message_count"] for t in topics)),
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t["name"],
                    "type": t["type"],
                    "serialization_format": t.get("serialization_format", "cdr"),
                    "offered_qos_profiles": list(t.get("offered_qos_profiles") or []),
                    "type_description_hash": t.get("type_description_hash", ""),
                },
                "message_count": int(t["message_count"]),
            }
            for t in topics
        ],
        "compression_format": compression_format,
        "compression_mode": compression_mode,
        "relative_file_paths": list(relative_file_paths),
        "files": [
            {
                "path": f["path"],
                "starting_time": {"nanoseconds_since_epoch": int(f.get("start_ns") or 0)},
                "duration": {"nanoseconds": int((f.get("end_ns") or 0) - (f.get("start_ns") or 0))},
                "message_count": int(f.get("message_count", 0)),
            }
            for f in files
        ],
        "custom_data": dict(custom_data) if custom_data else None,
        "ros_distro": ros_distro,
    }}


def dump_metadata(metadata: dict[str, Any]) -> str:
    return yaml.safe_dump(metadata, sort_keys=False, default_flow_style=False, width=100_000)


def write_metadata(bag_dir: Path, metadata: dict[str, Any]) -> Path:
    """Write ``metadata.yaml`` atomically (temporary file + rename), so a kill never leaves half a file."""
    bag_dir = Path(bag_dir)
    target = bag_dir / METADATA_FILENAME
    tmp = bag_dir / f".{METADATA_FILENAME}.tmp"
    with open(tmp, "w", encoding="utf-8") as out:
        out.write(dump_metadata(metadata))
        out.flush()
        os.fsync(out.fileno())
    os.replace(tmp, target)
    return target


def read_metadata(bag_dir: Path) -> dict[str, Any] | None:
    """The ``rosbag2_bagfile_information`` map of ``bag_dir/metadata.yaml``, or None if there is none."""
    path = Path(bag_dir) / METADATA_FILENAME
    if not path.is_file():
        return None
    data = load_yaml(path)
    if not isinstance(data, dict) or "rosbag2_bagfile_information" not in data:
        raise FileFormatError(f"{path}: no rosbag2_bagfile_information map (not a rosbag2 metadata file)")
    return data["rosbag2_bagfile_information"]
