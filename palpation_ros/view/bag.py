"""A recorded bag played into a view on the bag's own time: each message is shown at its header
stamp (a message without a header at its log time), so the timeline is the run's."""
from __future__ import annotations

from pathlib import Path

from palpation_ros.bags.reader import BagReader
from palpation_ros.view.feed import TOPICS, GraphFeed


def play_bag(path: str | Path, feed: GraphFeed) -> dict[str, int]:
    """Every message of the view's topics in ``path``, in log-time order; the messages read per topic.
    ValueError naming the bag, the topic and the time of a message that cannot be shown."""
    reader = BagReader(path)
    present = [topic for topic in TOPICS if topic in reader.topics()]
    if not any(topic.endswith("joint_states") for topic in present):
        raise ValueError(f"bag {path} has no joint states to show (topics: {', '.join(reader.topics()) or 'none'})")
    read = dict.fromkeys(present, 0)
    for message in reader.messages(topics=present, decode=True):
        try:
            feed.handle(message.topic, message.decoded, message.log_time_ns / 1e9)
        except ValueError as err:
            raise ValueError(f"bag {path}: {message.topic} at {message.log_time_ns} ns: {err}") from None
        read[message.topic] += 1
    return read
