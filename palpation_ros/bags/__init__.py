"""rosbag2-compatible MCAP bags: writing, reading and summarising (no rclpy here).

- :mod:`.msgdefs`: full ``ros2msg`` message definitions from installed ``.msg`` files.
- :mod:`.qos`: offered QoS profiles in rosbag2's YAML form.
- :mod:`.metadata`: ``metadata.yaml`` (rosbag2 version 9).
- :mod:`.writer`: :class:`BagWriter` (serialized CDR in, bag directory out).
- :mod:`.reader`: :class:`BagReader` (raw or mcap-ros2-support decoded messages), :func:`info`.
"""
from palpation_ros.bags.msgdefs import MessageDefinitionNotFound, message_definition, type_description_hash
from palpation_ros.bags.reader import BagMessage, BagReader, TopicInfo, bag_files, info, read_messages, scan_file
from palpation_ros.bags.writer import BagWriteFailed, BagWriter

__all__ = [
    "BagMessage", "BagReader", "BagWriteFailed", "BagWriter", "MessageDefinitionNotFound", "TopicInfo", "bag_files", "info",
    "message_definition", "read_messages", "scan_file", "type_description_hash",
]
