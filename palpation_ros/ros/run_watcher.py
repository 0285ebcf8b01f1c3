"""The launched graph while it runs (``palpation launch``): its Trigger service, its end, its recording."""
from __future__ import annotations

import os
import time
from pathlib import Path

from std_srvs.srv import Trigger

from palpation_ros.graph.diagnostics import status_values
from palpation_ros.graph.scenarios import RECORDER
from palpation_ros.ros.loop import take_waiting
from palpation_ros.ros.messages import message_class
from palpation_ros.ros.qos import profile
from palpation_ros.ros.tool_node import TOOL_NODE, ToolNode
from palpation_ros.topics import TOPICS


class TriggerFailed(RuntimeError):
    """The scenario's Trigger service is missing, silent, or answered that it failed."""


class RecordingStopped(RuntimeError):
    """The recorder could not write the bag (a full disk...): the point of a recorded run is lost."""


class RunWatcher(ToolNode):
    """While the graph runs: calls the scenario's Trigger service once, watches its ``until`` topic and,
    recording to ``bag``, the recorder's /diagnostics: ``recording_stopped`` is why it stopped writing
    that bag (it says so at once; matched by the bag's path, as each site of two may record one)."""

    def __init__(self, scenario, bag: Path | None = None):
        super().__init__(f"{TOOL_NODE}_watch_{os.getpid()}")
        self.scenario, self.finished = scenario, None
        self.bag, self.recording_stopped = str(bag) if bag else None, None
        self.executor.add_node(self.node)
        if scenario.until is not None:
            topic, self.says_finished = scenario.until
            type_name, qos = TOPICS[topic]
            self.node.create_subscription(message_class(type_name), topic, self._check, profile(qos))
        if bag is not None:
            self.diagnostics = self.node.create_subscription(
                message_class("diagnostic_msgs/msg/DiagnosticArray"), "/diagnostics", self._check_recorder, 50)

    def _check(self, msg) -> None:
        self.finished = self.finished or self.says_finished(msg)

    def _check_recorder(self, msg) -> None:
        for status in msg.status:
            values = status_values(status)
            if status.name == RECORDER and values.get("bag") == self.bag and values.get("stopped"):
                self.recording_stopped = self.recording_stopped or status.message

    def call_trigger(self, should_stop, timeout_s: float = 30.0) -> None:
        """Call the scenario's Trigger service; TriggerFailed if it is not there or says it failed."""
        if not self.scenario.trigger:
            return
        client = self.node.create_client(Trigger, self.scenario.trigger)
        deadline = time.monotonic() + timeout_s
        while not client.service_is_ready():
            if should_stop() or time.monotonic() > deadline:
                raise TriggerFailed(f"the service {self.scenario.trigger} did not come up within {timeout_s:.0f} s")
            self.executor.spin_once(timeout_sec=0.1)
        future = client.call_async(Trigger.Request())
        while not future.done():
            if should_stop() or time.monotonic() > deadline:
                raise TriggerFailed(f"no answer from {self.scenario.trigger} within {timeout_s:.0f} s")
            self.executor.spin_once(timeout_sec=0.1)
        answer = future.result()
        print(f"{self.scenario.trigger}: {answer.message}", flush=True)
        if not answer.success:
            raise TriggerFailed(f"{self.scenario.trigger} failed: {answer.message}")

    def spin(self, seconds: float) -> None:
        self.executor.spin_once(timeout_sec=seconds)

    def stopped_recording(self) -> bool:
        """Whether the recorder said it stopped writing the bag, from every /diagnostics message waiting
        (all at once: one executor callback per call fell 0.5 s behind the statuses in a loaded start)."""
        if self.bag is not None:
            for msg, _ in take_waiting(self.diagnostics):
                self._check_recorder(msg)
        return self.recording_stopped is not None
