"""palpation_ros.bags (no ROS graph): definitions, writer → reader, rosbag2 metadata, splits, truncation,
rosbags and mcap-ros2-support compatibility, and ``palpation bag info --json``."""
from __future__ import annotations

import errno
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from palpation_ros.bags import (BagReader, BagWriteFailed, BagWriter, MessageDefinitionNotFound, info,
                                message_definition)
from palpation_ros.bags.msgdefs import SEPARATOR
from palpation_ros.bags.qos import dump_profiles, make_profile, parse_profiles
from palpation_ros.bags.writer import size_text

from tmpfs import small_disk

T0 = 1_700_000_000_000_000_000
JOINTS = [f"panda_joint{i}" for i in range(1, 8)]
BEST_EFFORT = make_profile(reliability="best_effort", depth=1, deadline_ns=2**63 - 1)


def joint_state(i: int) -> JointState:
    # Every array filled: rmw_fastrtps' rmw_serialize sizes its buffer by an estimate that overshoots
    # for empty sequences (trailing bytes), which strict CDR readers such as rosbags reject.
    msg = JointState(name=JOINTS, position=[i * 1e-3 + k for k in range(7)], velocity=[0.5] * 7, effort=[i * 0.1] * 7)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(T0 + i * 2_000_000, 10**9)
    msg.header.frame_id = "world"
    return msg


def write_bag(path: Path, n: int = 1000, **options) -> dict[str, list[bytes]]:
    """n JointStates at 500 Hz (best effort) and a String every 10th (reliable default QoS)."""
    written: dict[str, list[bytes]] = {"/leader/joint_states": [], "/note": []}
    with BagWriter(path, **options) as writer:
        writer.add_topic("/leader/joint_states", "sensor_msgs/msg/JointState", [BEST_EFFORT])
        writer.add_topic("/note", "std_msgs/String", [make_profile()])
        for i in range(n):
            data = serialize_message(joint_state(i))
            writer.write("/leader/joint_states", data, T0 + i * 2_000_000)
            written["/leader/joint_states"].append(data)
            if i % 10 == 0:
                data = serialize_message(String(data=f"note {i}"))
                writer.write("/note", data, T0 + i * 2_000_000 + 1000)
                written["/note"].append(data)
    return written


def test_message_definition_matches_rosbag2_layout():
    text = message_definition("sensor_msgs/msg/JointState")
    own = (Path(sys.prefix) / "share/sensor_msgs/msg/JointState.msg").read_text()
    assert text.startswith(own)
    blocks = text.split(f"\n{SEPARATOR}\n")
    names = [b.splitlines()[0] for b in blocks[1:]]
    # depth first, each nested type once, named as the .msg writes it
    assert names == ["MSG: std_msgs/Header", "MSG: builtin_interfaces/Time"]
    assert "int32 sec" in blocks[2] and "uint32 nanosec" in blocks[2]
    wrench = message_definition("geometry_msgs/WrenchStamped")
    assert [b.splitlines()[0] for b in wrench.split(f"\n{SEPARATOR}\n")[1:]] == [
        "MSG: geometry_msgs/Wrench", "MSG: geometry_msgs/Vector3", "MSG: std_msgs/Header",
        "MSG: builtin_interfaces/Time"]
    assert message_definition("std_msgs/msg/String") == (Path(sys.prefix) / "share/std_msgs/msg/String.msg").read_text()
    with pytest.raises(MessageDefinitionNotFound, match="NoSuchType.msg"):
        message_definition("std_msgs/msg/NoSuchType")


def test_qos_string_round_trip():
    text = dump_profiles([BEST_EFFORT])
    assert text.splitlines()[:4] == ["- history: keep_last", "  depth: 1", "  reliability: best_effort",
                                     "  durability: volatile"]
    assert "  deadline:\n    sec: 9223372036\n    nsec: 854775807" in text
    assert parse_profiles(text) == [BEST_EFFORT]
    # rosbag2 <= v8 wrote the enums as integers
    v8 = "- history: 1\n  depth: 5\n  reliability: 2\n  durability: 1\n  deadline: {sec: 0, nsec: 0}\n" \
         "  lifespan: {sec: 0, nsec: 0}\n  liveliness: 1\n  liveliness_lease_duration: {sec: 0, nsec: 0}\n" \
         "  avoid_ros_namespace_conventions: false"
    assert parse_profiles(v8)[0]["reliability"] == "best_effort"
    assert parse_profiles(v8)[0]["durability"] == "transient_local"


def test_round_trip_and_metadata(tmp_path):
    bag = tmp_path / "run1"
    written = write_bag(bag, n=1000, compression="zstd", chunk_size=16 * 1024)
    assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml", "run1_0.mcap"]

    reader = BagReader(bag)
    messages = list(reader.messages())
    assert [m.log_time_ns for m in messages] == sorted(m.log_time_ns for m in messages)
    got = {t: [m.data for m in messages if m.topic == t] for t in written}
    assert got == written  # byte for byte, per topic, in order
    assert deserialize_message(got["/leader/joint_states"][123], JointState).position[0] == pytest.approx(0.123)
    assert reader.truncated_files == {}
    topics = reader.topics()
    assert topics["/leader/joint_states"].offered_qos_profiles == [BEST_EFFORT]
    assert topics["/leader/joint_states"].type_hash.startswith("RIHS01_")

    m = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert m["version"] == 9 and m["storage_identifier"] == "mcap" and m["ros_distro"] == "jazzy"
    assert m["relative_file_paths"] == ["run1_0.mcap"]
    assert m["message_count"] == 1100
    assert m["starting_time"]["nanoseconds_since_epoch"] == T0
    assert m["duration"]["nanoseconds"] == 999 * 2_000_000
    assert m["compression_format"] == "" and m["compression_mode"] == ""
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in m["topics_with_message_count"]}
    assert counts == {"/leader/joint_states": 1000, "/note": 100}
    js = m["topics_with_message_count"][0]["topic_metadata"]
    assert js["type"] == "sensor_msgs/msg/JointState" and js["serialization_format"] == "cdr"
    assert js["offered_qos_profiles"] == [BEST_EFFORT]  # v9: a YAML sequence, not a string
    assert js["type_description_hash"].startswith("RIHS01_")
    assert m["files"] == [{"path": "run1_0.mcap", "starting_time": {"nanoseconds_since_epoch": T0},
                           "duration": {"nanoseconds": 999 * 2_000_000}, "message_count": 1100}]

    from mcap.reader import make_reader
    with open(bag / "run1_0.mcap", "rb") as f:
        r = make_reader(f)
        header, summary = r.get_header(), r.get_summary()
    assert header.profile == "ros2" and header.library.startswith("palpation_ros ")
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
    channel = next(c for c in summary.channels.values() if c.topic == "/leader/joint_states")
    assert parse_profiles(channel.metadata["offered_qos_profiles"]) == [BEST_EFFORT]
    assert len(summary.chunk_indexes) > 3 and {c.compression for c in summary.chunk_indexes} == {"zstd"}


def test_mcap_ros2_decodes(tmp_path):
    write_bag(tmp_path / "b", n=200, compression="lz4")
    decoded = [m for m in BagReader(tmp_path / "b").messages(decode=True)]
    states = [m.decoded for m in decoded if m.topic == "/leader/joint_states"]
    assert len(states) == 200
    assert list(states[50].name) == JOINTS and states[50].position[0] == pytest.approx(0.05)
    assert states[50].header.frame_id == "world"
    notes = [m.decoded.data for m in decoded if m.topic == "/note"]
    assert notes[:3] == ["note 0", "note 10", "note 20"]
    # and the plain mcap-ros2-support reader on the file directly
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with open(tmp_path / "b" / "b_0.mcap", "rb") as f:
        plain = [m for *_, m in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()]
    assert len(plain) == 220
    assert [m.data for m in plain if hasattr(m, "data")][-1] == "note 190"


def test_topics_read_through_the_indexes_match_a_full_read(tmp_path):
    write_bag(tmp_path / "i", n=2000, compression="zstd", chunk_size=8 * 1024)
    reader = BagReader(tmp_path / "i")
    assert reader.scans[0].complete and len(reader.scans[0].chunk_indexes) > 3  # opened through its summary
    everything = list(reader.messages())
    start_ns = T0 + 1000 * 2_000_000
    assert list(reader.messages(topics=["/note"])) == [m for m in everything if m.topic == "/note"]
    assert list(reader.messages(topics=["/note"], start_ns=start_ns)) == \
        [m for m in everything if m.topic == "/note" and m.log_time_ns >= start_ns]


def test_a_corrupt_chunk_or_message_in_a_complete_file_names_the_file(tmp_path):
    bag = tmp_path / "k"
    write_bag(bag, n=500, chunk_size=4096)
    mcap = bag / "k_0.mcap"
    data = bytearray(mcap.read_bytes())
    data[len(data) // 3: len(data) // 3 + 64] = b"\xff" * 64  # the summary and footer stay whole
    mcap.write_bytes(bytes(data))
    with pytest.raises(ValueError, match=r"k_0\.mcap: corrupt MCAP chunk at byte \d+"):
        list(BagReader(bag).messages(topics=["/note"]))
    from palpation_ros.cli.demos import _complete

    assert not _complete(bag)  # `palpation demos --resume` records it again
    write_bag(tmp_path / "whole", n=500, chunk_size=4096)
    assert _complete(tmp_path / "whole")
    with BagWriter(tmp_path / "short") as writer:
        writer.add_topic("/leader/joint_states", "sensor_msgs/msg/JointState")
        writer.write("/leader/joint_states", serialize_message(joint_state(0))[:40], T0)
    with pytest.raises(ValueError, match=r"short_0\.mcap: the /leader/joint_states message logged at "
                                         r"\d+ ns does not decode as sensor_msgs/msg/JointState"):
        list(BagReader(tmp_path / "short").messages(decode=True))


def test_big_endian_cdr_decodes(tmp_path):
    """The decoder follows each message's CDR encapsulation (rosbags writes a big-endian one)."""
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    types = store.types
    point = types["geometry_msgs/msg/PointStamped"](
        header=types["std_msgs/msg/Header"](stamp=types["builtin_interfaces/msg/Time"](sec=5, nanosec=7),
                                            frame_id="world"),
        point=types["geometry_msgs/msg/Point"](x=1.5, y=-2.0, z=3.25))
    with BagWriter(tmp_path / "be") as writer:
        writer.add_topic("/poi", "geometry_msgs/msg/PointStamped")
        for i, little_endian in enumerate((True, False)):
            writer.write("/poi", bytes(store.serialize_cdr(point, "geometry_msgs/msg/PointStamped",
                                                           little_endian=little_endian)), T0 + i)
    decoded = [m.decoded for m in BagReader(tmp_path / "be").messages(decode=True)]
    assert [(m.header.stamp.sec, m.header.stamp.nanosec, m.point.x, m.point.y, m.point.z) for m in decoded] == \
        [(5, 7, 1.5, -2.0, 3.25)] * 2


def test_split_by_size_and_duration(tmp_path):
    written = write_bag(tmp_path / "s", n=3000, compression="zstd", chunk_size=8 * 1024, max_file_size=40_000)
    reader = BagReader(tmp_path / "s")
    assert len(reader.files) >= 3
    assert [p.name for p in reader.files[:3]] == ["s_0.mcap", "s_1.mcap", "s_2.mcap"]
    m = yaml.safe_load((tmp_path / "s" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert m["relative_file_paths"] == [p.name for p in reader.files]
    assert sum(f["message_count"] for f in m["files"]) == 3300
    messages = list(reader.messages())
    assert [x.data for x in messages if x.topic == "/leader/joint_states"] == written["/leader/joint_states"]
    times = [x.log_time_ns for x in messages]
    assert times == sorted(times)
    # every file but the last reached the size limit (within one chunk)
    assert all(p.stat().st_size >= 40_000 for p in reader.files[:-1])

    write_bag(tmp_path / "d", n=2500, max_file_duration_s=1.0)  # 5 s of data
    d = BagReader(tmp_path / "d")
    assert len(d.files) == 5
    assert sum(1 for _ in d.messages()) == 2750


def test_rosbags_reads_the_bag(tmp_path):
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    write_bag(tmp_path / "rb", n=1200, max_file_size=30_000, chunk_size=8 * 1024)
    assert len(list((tmp_path / "rb").glob("*.mcap"))) >= 2
    with Reader(tmp_path / "rb") as reader:
        assert reader.message_count == 1320
        assert {c.topic: c.msgcount for c in reader.connections} == {"/leader/joint_states": 1200, "/note": 120}
        js = next(c for c in reader.connections if c.topic == "/leader/joint_states")
        assert js.ext.offered_qos_profiles[0].reliability.name == "BEST_EFFORT"
    with AnyReader([tmp_path / "rb"], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        positions, notes = [], []
        for connection, _t, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            if connection.topic == "/leader/joint_states":
                positions.append(float(msg.position[0]))
            else:
                notes.append(msg.data)
    assert len(positions) == 1200 and positions[100] == pytest.approx(0.1)
    assert notes[-1] == "note 1190"


def test_truncated_file_reads_complete_chunks(tmp_path):
    bag = tmp_path / "t"
    written = write_bag(bag, n=3000, compression="zstd", chunk_size=8 * 1024)
    mcap = bag / "t_0.mcap"
    data = mcap.read_bytes()
    mcap.write_bytes(data[: int(len(data) * 0.7)])

    reader = BagReader(bag)
    assert list(reader.truncated_files) == [str(mcap)]
    assert "truncated" in reader.truncated_files[str(mcap)]
    states = [m.data for m in reader.messages() if m.topic == "/leader/joint_states"]
    # a prefix of what was written, and most of it (the cut loses at most the chunk it falls in
    # plus the summary, which 70 % leaves well clear of)
    assert states == written["/leader/joint_states"][: len(states)]
    assert 0.5 * 3000 < len(states) < 3000
    summary = info(bag)
    assert summary["truncated"] is True and summary["files"][0]["truncated"] is True
    assert {t["name"]: t["count"] for t in summary["topics"]}["/leader/joint_states"] == len(states)
    assert next(m for m in reader.messages(decode=True)).decoded.name[0] == "panda_joint1"


def test_a_full_disk_stops_the_bag_where_it_is_whole(tmp_path):
    """A write that finds the disk full stops the bag at once: BagWriteFailed names the bag and the free
    space, the file ends at its last complete chunk, metadata.yaml lists every file and counts no more
    than the reader reads (exactly as many when the space the cut freed held its last rewrite)."""
    with small_disk(tmp_path / "disk", "256k") as disk:
        writer = BagWriter(disk / "b", chunk_size=8 * 1024, max_file_size=100_000)
        writer.add_topic("/leader/joint_states", "sensor_msgs/msg/JointState", [BEST_EFFORT])
        with pytest.raises(BagWriteFailed) as failed:
            for i in range(1_000_000):
                state = joint_state(i)
                state.effort = list(os.urandom(7))  # less compressible: the disk fills sooner
                writer.write("/leader/joint_states", serialize_message(state), T0 + i * 2_000_000)
        assert failed.value.errno == errno.ENOSPC and failed.value.reason == "disk full"
        assert f"cannot write the bag {disk / 'b'}: No space left on device" in str(failed.value)
        assert failed.value.free_bytes is not None and f"{size_text(failed.value.free_bytes)} free" in str(failed.value)
        with pytest.raises(ValueError, match="stopped after a failed write"):
            writer.write("/leader/joint_states", b"", T0)
        writer.close()  # nothing more to do, and no error
        reader = BagReader(disk / "b")
        assert reader.truncated_files  # the last file: no summary, and no half record either
        assert all("no footer" in why for why in reader.truncated_files.values()), reader.truncated_files
        read = sum(1 for _ in reader.messages(decode=True))
        listed = yaml.safe_load((disk / "b" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        assert read > 1000 and listed["message_count"] <= read
        assert [f["path"] for f in listed["files"]] == [p.name for p in reader.files]


def test_corrupt_and_missing_files_give_clear_errors(tmp_path):
    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(os.urandom(4096))
    with pytest.raises(ValueError, match=r"garbage\.mcap: not an MCAP file"):
        BagReader(garbage)
    with pytest.raises(ValueError, match=r"garbage\.mcap: not an MCAP file"):
        info(garbage)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        info(tmp_path / "nowhere")
    # a bag whose chunk bytes were overwritten in the middle
    bag = tmp_path / "c"
    write_bag(bag, n=500, chunk_size=4096)
    mcap = bag / "c_0.mcap"
    data = bytearray(mcap.read_bytes())
    data[len(data) // 3: len(data) // 3 + 64] = b"\xff" * 64
    data = data[: int(len(data) * 0.9)]  # and no footer, so the reader must scan the records
    mcap.write_bytes(bytes(data))
    with pytest.raises(ValueError, match=r"c_0\.mcap"):
        list(BagReader(bag).messages())
    with pytest.raises(FileExistsError):
        BagWriter(bag)


def test_bag_info_cli_json(tmp_path):
    write_bag(tmp_path / "cli", n=500)
    out = subprocess.run([sys.executable, "-m", "palpation_ros.cli.main", "bag", "info", str(tmp_path / "cli"),
                          "--json"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    assert summary["duration_s"] == pytest.approx(499 * 0.002)
    topics = {t["name"]: t for t in summary["topics"]}
    assert set(topics) == {"/leader/joint_states", "/note"}
    for t in topics.values():
        assert {"name", "type", "count", "rate_hz"} <= set(t)
    assert topics["/leader/joint_states"]["type"] == "sensor_msgs/msg/JointState"
    assert topics["/leader/joint_states"]["count"] == 500
    assert topics["/leader/joint_states"]["rate_hz"] == pytest.approx(500.0)
    assert topics["/note"]["count"] == 50 and topics["/note"]["rate_hz"] == pytest.approx(50.0)

    table = subprocess.run([sys.executable, "-m", "palpation_ros.cli.main", "bag", "info", str(tmp_path / "cli")],
                           capture_output=True, text=True, timeout=60)
    assert table.returncode == 0 and "/leader/joint_states" in table.stdout and "500.0" in table.stdout

    (tmp_path / "bad.mcap").write_bytes(b"not an mcap file at all")
    bad = subprocess.run([sys.executable, "-m", "palpation_ros.cli.main", "bag", "info", str(tmp_path / "bad.mcap")],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2
    assert bad.stderr.startswith("palpation bag: error:") and "bad.mcap" in bad.stderr


def test_a_writers_sequence_numbers_show_the_samples_that_never_came():
    from palpation_ros.bags.sequence_gaps import SequenceGaps

    gaps = SequenceGaps()
    assert [gaps.add(n) for n in (1, 2, 3, 7, 8, 10)] == [0, 0, 0, 3, 0, 1]
    assert gaps.missing == 4
    assert gaps.add(2) == 0 and gaps.add(3) == 0  # a restarted writer counts afresh
    gaps.restart()
    assert gaps.add(40) == 0 and gaps.add(None) == 0 and gaps.missing == 4
