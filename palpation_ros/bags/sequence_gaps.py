"""Samples missing from a recorded stream, read from the sequence numbers its writer gave them.

DDS numbers each writer's samples 1, 2, 3, ... and hands the number to the reader
(``publication_sequence_number`` of rclpy's message info). DDS's own ``message_lost`` event does not
see every loss: a reliable writer whose history (keep last 500, 1 s of a 500 Hz stream) overwrote
samples this reader had not acknowledged announces them as irrelevant (a GAP), and the reader takes
that as no loss at all. On a loaded machine a stalled recorder missed 4300 of the wall's 6900
feedback wrenches that way, every one unreported. A jump in the numbers shows each of them.

The numbers are a writer's own, so a topic with several writers (``/diagnostics``) interleaves
them: count only while the topic has one publisher, and start afresh when it has a new one (the
numbers going back: a restarted writer).
"""
from __future__ import annotations


class SequenceGaps:
    """``add`` each sample's sequence number in the order taken; ``missing`` counts the skipped ones."""

    def __init__(self):
        self.last: int | None = None
        self.missing = 0

    def add(self, sequence: int | None) -> int:
        """The samples skipped before this one (0 for the first, or after a restart)."""
        skipped = 0
        if sequence is not None and self.last is not None and sequence > self.last + 1:
            skipped = sequence - self.last - 1
        self.missing += skipped
        self.last = sequence
        return skipped

    def restart(self) -> None:
        """Forget the last number (the topic's writers changed): the next sample starts afresh."""
        self.last = None
