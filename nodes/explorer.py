"""explorer: Bayesian exploration of palpation actions (seed 002) on the follower, over the graph.

Drives the follower (``mode:=replay``) through every palpation of the run (``exploration/session.py``:
each action on each class ``samples`` times, the class's sites in turn): publishes each palpation's
timed path (approach, press, the action's sinusoids, retreat: ``exploration/plan.py``, the path the
in-process rig executes) on /path/generated, follows its execution on /follower/path_status, keeps
the /tactile/forces readings with their stamps (the follower state each was computed from) and takes
the reading nearest each of the action's sample times. When every palpation is done it runs the framework
(``exploration/analysis.py``) on what it read: a ``result:`` log line, the whole result as JSON in
``result_file``, the headline numbers on /diagnostics, and the palpations themselves as an NPZ
dataset in ``dataset_file`` (the format ``palpation explore --dataset`` reads). Parameters:
config/exploration.yaml.
"""
import json
import time
from pathlib import Path

import numpy as np
from nav_msgs.msg import Path as PathMsg
from sensor_msgs.msg import Image

from palpation_ros.exploration.actions import ExplorerConfig, describe, parse_action_ids
from palpation_ros.exploration.analysis import analyse
from palpation_ros.exploration.rig import select_channel
from palpation_ros.exploration.session import ExplorationRun, readings_at
from palpation_ros.phantoms.phantom import Phantom
from palpation_ros.robots.panda_model import PandaConfig, PandaModel
from palpation_ros.ros.diagnostics import ERROR, OK, WARN, CountingPublisher, Diagnostics, InputMonitor
from palpation_ros.ros.messages import path_msg, stamp_seconds
from palpation_ros.ros.node import PalpationNode
from palpation_ros.ros.params import ConfigParameters, declare
from palpation_ros.ros.path_status import PathStatusWatch
from palpation_ros.ros.process import main_for
from palpation_ros.ros.qos import LATCHED_QOS, STATE_READER_QOS
from palpation_ros.sensors.taxels import FORCES_TOPIC, taxel_readings
from palpation_ros.topics import WORLD_FRAME

STEP_PERIOD_S = 0.02
MAX_SAMPLE_GAP_S = 0.05   # the skin publishes at 100 Hz: a larger gap is a stalled stream
START_TIMEOUT_S = 30.0    # a path the follower has not started by then is reported and sent again


class ExplorerNode(PalpationNode):
    def __init__(self):
        super().__init__("explorer")
        self.config = ConfigParameters(self, ExplorerConfig).config
        self.phantom = Phantom.load(declare(self, "phantom", "training_phantom_1",
                                                     "phantom name in config/phantoms/"))
        classes = declare(self, "classes", "", "comma-separated classes (empty: every site label)")
        actions = declare(self, "actions", "all", "on/off action ids: 'all', '0,7,63' or '0-15'")
        self.result_file = declare(self, "result_file", "", "write the result as JSON here (empty: no file)")
        self.dataset_file = declare(self, "dataset_file", "",
                                             "save what the skin felt as an NPZ dataset here (empty: no file)")
        classes = [c.strip() for c in classes.split(",") if c.strip()] or sorted({s.label for s in self.phantom.sites})
        model = PandaModel(ConfigParameters(self, PandaConfig).config)
        _, down = model.tool_pose(model.ready_q)
        self.run = ExplorationRun(self.phantom, self.config, classes, parse_action_ids(actions), down)
        self.path_pub = CountingPublisher(self, PathMsg, "/path/generated", LATCHED_QOS)
        self.create_subscription(Image, FORCES_TOPIC, self.receive_taxels, STATE_READER_QOS)
        self.path = PathStatusWatch(self)
        self.taxels = InputMonitor("tactile_taxels", 100.0)
        self.current = None        # (task, plan, path stamp s, sent at s)
        self.buffer_t: list[float] = []
        self.buffer: list[np.ndarray] = []
        self.aborted = 0
        self.result: dict | None = None
        self.failed = ""
        self.create_timer(STEP_PERIOD_S, self.step)
        self.diagnostics = Diagnostics(self, [self.taxels])
        self.diagnostics.extra = self.report
        self.diagnostics.level_check = self.level
        self.get_logger().info(f"{len(self.run.tasks)} palpations of '{self.phantom.name}' "
                               f"({', '.join(classes)}; {len({t.action for t in self.run.tasks})} actions)")

    def now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def receive_taxels(self, msg: Image) -> None:
        try:
            readings = taxel_readings(msg, msg.height, msg.width, FORCES_TOPIC)
        except ValueError as err:
            self.get_logger().warn(f"ignored a taxel image: {err}", throttle_duration_sec=1.0)
            return
        stamp_s = stamp_seconds(msg.header)  # when the pad was where the reading was computed
        self.taxels.received(stamp_s)
        if self.current is not None:
            self.buffer_t.append(stamp_s)
            self.buffer.append(readings)

    def send(self) -> None:
        task = self.run.next_task
        plan = self.run.plan(task)
        path = plan.timed_path(self.config.path_period_s)
        stamp = self.now_s()  # a unique stamp names this path in the follower's status; past = start at once
        self.path_pub.publish(path_msg(self.now_s(), WORLD_FRAME, path.positions_m, path.rotations,
                                       self.config.path_period_s, stamp))
        self.current = (task, plan, stamp, time.monotonic())
        self.path.expect(stamp)
        self.buffer_t, self.buffer = [], []

    def step(self) -> None:
        if self.result is not None or self.failed:
            return
        if self.current is None:
            if self.path_pub.publisher.get_subscription_count() == 0:
                return  # the follower is not listening yet
            self.send()
            return
        task, plan, _, sent = self.current
        state = self.path.status.get("state")
        if state not in ("executing", "done", "aborted"):
            if time.monotonic() - sent > START_TIMEOUT_S:
                self.get_logger().warn(f"the follower has not started palpation {len(self.run.images)} in "
                                       f"{START_TIMEOUT_S:.0f} s (status {self.path.status or 'none'}): sending it again")
                self.send()
            return
        sample_times = float(self.path.status["start_s"]) + plan.sample_times_s
        if state == "executing" or self.now_s() < sample_times[-1] + MAX_SAMPLE_GAP_S:
            return
        try:
            readings = readings_at(np.array(self.buffer_t), np.array(self.buffer), sample_times, MAX_SAMPLE_GAP_S)
        except ValueError as err:
            self.get_logger().warn(f"palpation {len(self.run.images)} ({task.label}, action {task.action}): {err}; "
                                   "palpating again")
            self.current = None
            return
        self.aborted += state == "aborted"
        self.run.record(select_channel(readings, self.config.channel), state == "aborted")
        self.current = None
        if self.run.done:
            self.finish()

    def finish(self) -> None:
        dataset = self.run.dataset()
        if self.dataset_file:
            dataset.save(self.dataset_file)
        try:
            result = analyse(dataset, self.config.train_fraction, self.config.seed,
                             protocol=self.config.protocol, small=self.config.small_data)
        except ValueError as err:
            self.failed = str(err)
            self.get_logger().error(f"the analysis failed: {err}")
            return
        for entry in result["actions"]:
            entry["description"] = describe(self.run.actions[entry["action"]])
        result["aborted"] = self.aborted
        result["phantom"] = self.phantom.name
        self.result = result
        if self.result_file:
            Path(self.result_file).write_text(json.dumps(result))
        it = result["iterations_to_best"]
        self.get_logger().info(
            f"result: {result['palpations']} palpations, best action {result['best_action']} "
            f"({describe(self.run.actions[result['best_action']])}) held-out accuracy {result['best_accuracy']:.3f}, "
            f"average {result['average_accuracy']:.3f}; iterations to best: Bayesian {it['bayesian']}, grid {it['grid']}; "
            f"{self.aborted} aborted" + (f"; written to {self.result_file}" if self.result_file else ""))

    def report(self) -> list[tuple[str, str]]:
        out = [("palpations_done", str(len(self.run.images))), ("palpations_total", str(len(self.run.tasks))),
               ("aborted", str(self.aborted)), ("path_state", self.path.status.get("state", "none"))]
        if self.result is not None:
            out += [("best_action", str(self.result["best_action"])),
                    ("best_accuracy", f"{self.result['best_accuracy']:.4f}"),
                    ("average_accuracy", f"{self.result['average_accuracy']:.4f}"),
                    ("iterations_to_best_bayesian", str(self.result["iterations_to_best"]["bayesian"])),
                    ("iterations_to_best_grid", str(self.result["iterations_to_best"]["grid"])),
                    ("result_file", self.result_file)]
        return out

    def level(self) -> tuple[int, str]:
        if self.failed:
            return ERROR, f"analysis failed: {self.failed}"
        if self.result is not None:
            return OK, "finished"
        if self.aborted:
            return WARN, f"{self.aborted} palpation(s) aborted at the force limit"
        return OK, f"palpation {len(self.run.images) + 1} of {len(self.run.tasks)}"


def main(args=None):
    main_for(ExplorerNode, args)


if __name__ == "__main__":
    main()
