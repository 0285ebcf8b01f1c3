"""Scenarios: the nodes a run starts, in order, with their parameter overrides and the topics each
must publish before the run counts as started.

``SCENARIOS`` is the registry the launcher and ``palpation launch`` read: ``teleop`` (seed 000's
teleoperation), ``replay`` (its learned path on the follower), ``heart`` (seed 001) and ``explore``
(seed 002). A scenario may name a Trigger service the launcher calls once the graph runs and a
topic whose message says the run is complete.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable

from palpation_ros.topics import TOPICS

RECORDER = "recorder"

# The two places of a teleoperation (``--site``): the surgeon's console and the patient-side robot.
CONSOLE, ROBOT = "console", "robot"
SITES = (CONSOLE, ROBOT)


@dataclass(frozen=True)
class NodeSpec:
    """One node process: ``python -m palpation_ros.nodes.<node> --ros-args ... -p k:=v``.

    ``publishes``: topics the node must have a publisher on before the run counts as started (and
    that a bag of the run must hold). ``options``: launcher options this node takes as parameters,
    e.g. ``{"phantom": "phantom"}`` sets ``-p phantom:=<--phantom>``.
    """
    name: str
    node: str = ""  # module in palpation_ros.nodes (defaults to name)
    params: dict[str, Any] = field(default_factory=dict)
    publishes: tuple[str, ...] = ()
    options: dict[str, str] = field(default_factory=dict)
    flows: tuple[str, ...] = ()  # topics whose first message must have arrived before the next node starts
    params_files: tuple[str, ...] = ()  # params files in config/ layered over the launcher's (e.g. heart.yaml)
    site: str = ROBOT  # where it runs when the scenario is split over two hosts (docs/sites.md)
    split_params: dict[str, Any] = field(default_factory=dict)  # ... and its parameters then
    # The node gets the launcher's terminal (standard input and output; its log has only stderr) and
    # stays in the launcher's process group, the terminal's foreground one, so it may read keys.
    terminal: bool = False
    # It may share one process with its site's other such nodes (``compose_by_site``): each of its
    # ticks and answers takes well under a millisecond, so it never holds up the others' loops. Only a
    # node whose class may share a process (the node contract's ``solo_reason`` is None, ros/node.py;
    # tests/test_node_contract.py holds the scenarios to it): the composed process refuses the others.
    composable: bool = False
    parts: tuple["NodeSpec", ...] = ()  # a process of several nodes (nodes/__main__.py): these, built in order

    @property
    def module(self) -> str:
        return "palpation_ros.nodes" if self.parts else f"palpation_ros.nodes.{self.node or self.name}"

    @property
    def node_names(self) -> tuple[str, ...]:
        """The ROS node names this process runs."""
        return tuple(part.node or part.name for part in self.parts) or (self.node or self.name,)

    def with_params(self, **params: Any) -> "NodeSpec":
        return replace(self, params={**self.params, **params})


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    nodes: tuple[NodeSpec, ...]  # in start order
    records: tuple[str, ...] = ()  # topics a bag of the run also holds when they are published (optional ones)
    adapt: Callable[[list[NodeSpec], dict], list[NodeSpec]] | None = None  # option-dependent changes
    trigger: str = ""  # a std_srvs/Trigger service the launcher calls once the graph runs (its answer is printed)
    # (topic, message -> why the run is complete, or None): the run ends on its own when that says so
    until: tuple[str, Callable[[Any], str | None]] | None = None

    def configure(self, **options: Any) -> list[NodeSpec]:
        """The node list with launcher options (``phantom``, ``seed``...; None = not given) applied."""
        given = {k: v for k, v in options.items() if v is not None}
        out = []
        for spec in self.nodes:
            extra = {param: given[opt] for opt, param in spec.options.items() if opt in given}
            out.append(spec.with_params(**extra) if extra else spec)
        return self.adapt(out, given) if self.adapt is not None else out

    @property
    def expected_topics(self) -> dict[str, str]:
        """topic -> the node that publishes it."""
        return {topic: spec.name for spec in self.nodes for topic in spec.publishes}

    @property
    def topic_types(self) -> dict[str, tuple[str, str]]:
        """topic -> (type, QoS class) of every expected or recorded topic."""
        return {topic: TOPICS[topic] for topic in (*self.expected_topics, *self.records)}


def compose_by_site(specs: list[NodeSpec]) -> list[NodeSpec]:
    """The node list with each site's composable nodes in one process, named after the site, at the
    place of its last node (the teleop leader still starts last); the other nodes as they were.

    A message between processes costs its sender and its reader a wake-up each (50-100 µs on these
    VMs); within one process Fast DDS delivers it in-process (docs/performance.md). The price: a
    node's crash ends its site's process, and the site's nodes share one log and one core."""
    groups: dict[str, list[NodeSpec]] = {}
    for spec in specs:
        if spec.composable:
            groups.setdefault(spec.site, []).append(spec)
    out = []
    for spec in specs:
        group = groups.get(spec.site, []) if spec.composable else []
        if len(group) < 2:
            out.append(spec)
        elif spec is group[-1]:
            out.append(NodeSpec(spec.site, publishes=tuple(t for part in group for t in part.publishes),
                                flows=tuple(t for part in group for t in part.flows),
                                params_files=tuple(dict.fromkeys(f for part in group for f in part.params_files)),
                                site=spec.site, parts=tuple(group)))
    return out


OPERATORS = ("scripted", "keyboard")
# A person at this terminal in the demonstrator's place (nodes/keyboard_operator.py).
KEYBOARD_OPERATOR = NodeSpec("keyboard_operator", publishes=("/leader/operator_wrench",),
                             options={"phantom": "phantom"}, terminal=True, site=CONSOLE)


# The live stiffness map (nodes/stiffness_map.py): in the examine scenario, beside a keyboard
# operator (its screen shows the map), and in any scenario with ``palpation launch ... --map``.
MAP = NodeSpec("stiffness_map", publishes=("/stiffness_map/probability", "/stiffness_map/mean", "/stiffness_map/std",
                                          "/stiffness_map/inclusions"),
               params_files=("examination.yaml",), options={"phantom": "phantom"})


def with_map(specs: list[NodeSpec], phantom: str | None) -> list[NodeSpec]:
    """The node list with the stiffness map last (once), mapping ``phantom`` (None: the params file's)."""
    if any(spec.name == MAP.name for spec in specs):
        return specs
    return [*specs, MAP.with_params(phantom=phantom) if phantom else MAP]


def _adapt_teleop(specs: list[NodeSpec], given: dict) -> list[NodeSpec]:
    """``operator=keyboard``: the keyboard operator instead of the scripted demonstrator, and the map
    its screen shows."""
    operator = given.get("operator", "scripted")
    if operator not in OPERATORS:
        raise ValueError(f"unknown operator '{operator}'; choose one of {', '.join(OPERATORS)}")
    if operator == "scripted":
        return specs
    keyboard = KEYBOARD_OPERATOR.with_params(**{p: given[o] for o, p in KEYBOARD_OPERATOR.options.items() if o in given})
    out = []
    for spec in specs:
        if spec.name == "demonstrator":
            spec = keyboard
        elif spec.name == "leader_arm":
            spec = spec.with_params(wait_for_consumer_nodes="follower_arm,wall_model,keyboard_operator")
        out.append(spec)
    return with_map(out, given.get("phantom"))


TELEOP = Scenario(
    name="teleop",
    description="the scripted demonstrator teleoperating the follower over the phantom: both arms, the "
                "force-feedback wall and the tactile skin",
    # Start order. The nodes that only answer others come first, so each has a publisher (and the
    # recorder a subscription) before its input flows and no answer is published unrecorded: the
    # wall answers leader poses, the skin follower states, the demonstrator leader states. Then the
    # follower (it latches /phantom/points, which the wall waits for), and the leader last: it
    # starts the demonstration, with everything else already listening.
    nodes=(
        NodeSpec("wall_model", publishes=("/leader/feedback_wrench",), site=CONSOLE, composable=True),
        NodeSpec("tactile_sensor", publishes=("/tactile/image", "/tactile/forces", "/tactile/wrench"),
                 options={"phantom": "phantom", "seed": "seed"}, composable=True),
        NodeSpec("demonstrator", publishes=("/leader/operator_wrench",),
                 options={"phantom": "phantom", "seed": "seed"}, site=CONSOLE, composable=True),
        NodeSpec("follower_arm",
                 publishes=("/robot_description", "/phantom/points", "/follower/joint_states", "/follower/ee_pose",
                            "/follower/contact_wrench"),
                 # The leader (and so the demonstration) starts only once the follower is ticking.
                 flows=("/follower/joint_states",),
                 options={"phantom": "phantom"}, composable=True,
                 # At its own site the leader's stamps are on the console's clock.
                 split_params={"clock_offset_from": "robot_link"}),
        # Its first tick waits until the three nodes that answer its states have matched readers.
        NodeSpec("leader_arm", publishes=("/leader/joint_states", "/leader/ee_pose"),
                 params={"wait_for_consumer_nodes": "follower_arm,wall_model,demonstrator"}, site=CONSOLE,
                 composable=True),
    ),
    adapt=_adapt_teleop,
)

# "none": no predictor, the follower tracks the measured POI at the robot; "hold": the predictor relays
# the newest POI without predicting (split over two sites: the no-prediction baseline through the link).
HEART_MODELS = ("ar", "var", "lstm", "tcn", "hold", "none")


def _adapt_heart(specs: list[NodeSpec], given: dict) -> list[NodeSpec]:
    """``model=none``: no predictor, the follower tracks the measured POI; a data file given as an absolute path."""
    model = given.get("model", "var")
    if model not in HEART_MODELS:
        raise ValueError(f"unknown heart model '{model}'; choose one of {', '.join(HEART_MODELS)}")
    out = []
    for spec in specs:
        if spec.name == "heart_motion_predictor" and model == "none":
            spec = None
        elif spec.name == "heart_motion_predictor":
            spec = spec.with_params(model=model)
        elif spec.name == "follower_arm" and model == "none":
            spec = spec.with_params(track_topic="/heart/poi")
        elif spec.name == "heart_motion_source" and "data" in spec.params:
            data = str(spec.params["data"])
            if not data.startswith(("synthetic", "realistic")):
                if not Path(data).exists():
                    raise FileNotFoundError(f"heart-motion data not found: {data}")
                spec = spec.with_params(data=str(Path(data).resolve()))
        if spec is not None:
            out.append(spec)
    return out


HEART = Scenario(
    name="heart",
    description="beating-heart motion compensation (seed 001): the POI source, the online predictor and the "
                "follower tracking the predicted POI with a real arm's actuation delay",
    # The predictor and the follower listen before the source starts the data.
    nodes=(
        # At the console: the surgeon's system compensates the motion it sees, delayed by the link
        # (docs/sites.md), so its horizon covers the way there and back.
        NodeSpec("heart_motion_predictor", publishes=("/heart/poi_predicted",), params_files=("heart.yaml",),
                 options={"train_samples": "train_samples"}, site=CONSOLE,
                 split_params={"clock_offset_from": "console_link"}),
        # Nobody listens to the follower's state here unless recording (then the recorder already is).
        NodeSpec("follower_arm", params={"mode": "track", "wait_for_subscribers_s": 1.0},
                 publishes=("/robot_description", "/phantom/points", "/follower/joint_states", "/follower/ee_pose",
                            "/follower/contact_wrench"),
                 flows=("/follower/joint_states",), params_files=("heart.yaml",),
                 options={"phantom": "phantom", "score_after_s": "track_score_after_s",
                          "score_for_s": "track_score_for_s"}, composable=True),
        NodeSpec("heart_motion_source", publishes=("/heart/poi",), params_files=("heart.yaml",),
                 options={"data": "data", "loop": "loop"}, composable=True),
    ),
    records=("/heart/aux1", "/heart/aux2", "/heart/aux3"),
    adapt=_adapt_heart,
)

def _adapt_explore(specs: list[NodeSpec], given: dict) -> list[NodeSpec]:
    """The explorer's output files as absolute paths (each node runs in its own working directory)."""
    files = {param: str(Path(given[opt]).resolve()) for opt, param in (("result", "result_file"), ("save", "dataset_file"))
             if opt in given}
    return [spec.with_params(**files) if spec.name == "explorer" and files else spec for spec in specs]


# The skin and the follower executing /path/generated: what the explore and replay scenarios drive.
SKIN = NodeSpec("tactile_sensor", publishes=("/tactile/image", "/tactile/forces", "/tactile/wrench"),
                options={"phantom": "phantom", "seed": "seed"}, composable=True)
REPLAYING_FOLLOWER = NodeSpec("follower_arm", params={"mode": "replay"},
                              publishes=("/robot_description", "/phantom/points", "/follower/joint_states", "/follower/ee_pose",
                                         "/follower/contact_wrench", "/follower/path_status"),
                              flows=("/follower/joint_states",), options={"phantom": "phantom"}, composable=True)

EXPLORE = Scenario(
    name="explore",
    description="Bayesian exploration of palpation actions (seed 002): the explorer drives the follower "
                "(replay mode) through its palpations and classifies what the tactile skin felt",
    # The skin and the follower first; the explorer last: it sends its first path once the follower listens.
    nodes=(
        SKIN, REPLAYING_FOLLOWER,
        NodeSpec("explorer", publishes=("/path/generated",), params_files=("exploration.yaml",),
                 options={"phantom": "phantom", "seed": "seed", "actions": "actions", "samples": "samples",
                          "classes": "classes"}),
    ),
    adapt=_adapt_explore,
)


def _replay_finished(status_msg) -> str | None:
    """The follower's /follower/path_status (JSON) says the path is done or aborted."""
    status = json.loads(status_msg.data)
    if status.get("state") not in ("done", "aborted"):
        return None
    return f"the follower's replay is {status['state']}" + (f": {status['reason']}" if status.get("reason") else "")


def _adapt_replay(specs: list[NodeSpec], given: dict) -> list[NodeSpec]:
    """The model file and the demonstration bag as absolute paths, both required to exist."""
    files = {}
    for option, param, what in (("model", "model_file", "--model: the path model file (palpation train --out)"),
                                ("demo", "bag", "--demo: the demonstration bag whose first window starts the path")):
        if option not in given:
            raise ValueError(f"palpation launch replay needs {what}")
        path = Path(given[option])
        if not path.exists():
            raise FileNotFoundError(f"{what.split(':')[0]} {path} does not exist")
        files[param] = str(path.resolve())
    return [spec.with_params(**files) if spec.name == "path_generator" else spec for spec in specs]


REPLAY = Scenario(
    name="replay",
    description="the learned palpation path (seed 000) replayed by the follower: the path generator rolls it out "
                "from a demonstration's first window, the follower executes it, the skin feels it",
    nodes=(
        # The learned path follows the phantom's surface at the demonstrations' force (any phantom).
        SKIN, REPLAYING_FOLLOWER.with_params(replay_follow_surface=True),
        NodeSpec("path_generator", publishes=("/path/generated",),
                 options={"phantom": "phantom", "points": "path_points"}),
    ),
    adapt=_adapt_replay,
    trigger="/path_generator/generate",
    until=("/follower/path_status", _replay_finished),
)

def _examiner_reported(report_msg) -> str | None:
    """The examiner's /examiner/report (JSON): the examination is over; what it found, one line each."""
    report = json.loads(report_msg.data)
    lines = [f"the examiner reported {len(report['inclusions'])} inclusion(s) after {report['time_s']:.1f} s of "
             f"palpation ({report['strategy']}, {report['state']}; {report['presses']} presses, {report['slides']} "
             f"slides, coverage {report['coverage']:.0%}, max force {report['max_force_n']:.1f} N)"]
    for inc in report["inclusions"]:
        size = (f"diameter {1e3 * inc['diameter_m']:.1f} mm, depth {1e3 * inc['depth_m']:.1f} mm"
                if inc["diameter_m"] is not None and inc["depth_m"] is not None else "size not constrained")
        lines.append(f"  at ({1e3 * inc['x_m']:.1f}, {1e3 * inc['y_m']:.1f}, {1e3 * inc['z_m']:.1f}) mm in the "
                     f"phantom frame, {size}, confidence {inc['confidence']:.2f}")
    return "\n".join([*lines, "the examination is over"])


def _adapt_examine(specs: list[NodeSpec], given: dict) -> list[NodeSpec]:
    """The report file as an absolute path, for the examiner (each node runs in its own directory)."""
    if "report" not in given:
        return specs
    report = str(Path(given["report"]).resolve())
    return [spec.with_params(report_file=report) if spec.name == "examiner" else spec for spec in specs]


EXAMINE = Scenario(
    name="examine",
    description="adaptive examination (seed 000, phase 2): the examiner palpates where the live stiffness map is "
                "unsure, the follower executes its presses and slides, and it reports each inclusion's centre, "
                "size and depth",
    # The skin, the follower (paths follow its cloud, as the examiner plans on it) and the map first;
    # the examiner last: it sends its first path once the follower listens.
    nodes=(
        SKIN, REPLAYING_FOLLOWER.with_params(replay_follow_surface=True, replay_surface="cloud"), MAP,
        NodeSpec("examiner", publishes=("/path/generated", "/examiner/report"), params_files=("examination.yaml",),
                 options={"phantom": "phantom", "strategy": "strategy"}),
    ),
    adapt=_adapt_examine,
    until=("/examiner/report", _examiner_reported),
)

SCENARIOS: dict[str, Scenario] = {"teleop": TELEOP, "heart": HEART, "explore": EXPLORE, "replay": REPLAY,
                                  "examine": EXAMINE}


def get_scenario(name: str) -> Scenario:
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ValueError(f"unknown scenario '{name}'; available: {', '.join(sorted(SCENARIOS))}") from None


def recorder_spec(output: str, topics: list[str] | tuple[str, ...], **params: Any) -> NodeSpec:
    """The recorder node writing ``topics`` (exact names) to the bag directory ``output``.

    Topics are looked for every 50 ms (the recorder subscribes once a topic has a publisher), so a
    stream that starts with its node loses as little as discovery allows.
    """
    return NodeSpec(RECORDER, params={"output": str(output), "topics": list(topics), "discovery_period_s": 0.05,
                                      **params})


VIEWER = "viewer"


def viewer_spec(port: int = 9090, bind: str = "127.0.0.1", save: str | None = None,
                phantom: str | None = None, meshes: str | None = None) -> NodeSpec:
    """The viewer node (``palpation view``, ``palpation launch ... --view``): the page on ``port``,
    Rerun's gRPC server on ``port + 1``, both on ``bind``; ``save``: also write an .rrd file;
    ``meshes``: the arms' "collision" (the node's default) or "visual" meshes."""
    params: dict[str, Any] = {"port": int(port), "bind": bind}
    if meshes:
        params["meshes"] = meshes
    if save:
        params["save"] = str(Path(save).resolve())
    if phantom:
        params["phantom"] = phantom
    return NodeSpec(VIEWER, params=params)
