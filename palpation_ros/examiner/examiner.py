"""The examiner: palpates a phantom it knows only from the wrist camera, maps it, and reports its inclusions.

One examination, in the lockstep replay rig (``sim/replay.py``: the follower in replay mode with its
force regulation, 15 N limit and abort, the phantom's contact and the skin):

1. **The surface** from the wrist camera's cloud (``FollowerArm.scan_phantom``, as the wall's):
   ``surface.SurveyedSurface``, in the phantom's frame. Every press and slide is planned on
   it, and the stiffness map reads its indentations from it; the phantom's definition is the
   ground truth that scores the report (``scoring.py``), nothing else.
2. **The palpation**, by one of three strategies (``STRATEGIES``), as timed paths
   (``palpations.py``) the follower executes one after another:
   - ``grid``: a press at every node of a lattice over the top, spaced by the pad's footprint, so the
     footprints tile it (the dense baseline);
   - ``learned``: seed 000's learned path (``models/``), carried onto the surveyed surface
     surface-relatively as ``palpation replay`` carries it onto a phantom (``learning/surface.py``),
     and replayed with surface following;
   - ``adaptive``: slides over the top, a swath a pad wide each (the coarse pass), then presses
     where the map is least sure, until every cell is classified (docs/examination.md, "Adaptive
     examination").
3. **The map**: ``stiffness_map.StiffnessMap`` fed every reading with the pad's pose, on the
   surveyed surface (``map.SurveyMap``); its inclusions (centre, diameter, depth, confidence) are the report's.

Lengths in m, forces in N, times in simulated s unless named otherwise.
"""
from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Callable, Generator

import numpy as np

from palpation_ros.config import config_dir, node_params, read_params_file
from palpation_ros.control.modes import requested_path
from palpation_ros.control.path_tracking import ReplayConfig, TimedPath
from palpation_ros.examination.config import ExaminationConfig, StiffnessMapConfig
from palpation_ros.examination.coverage import covered_cells
from palpation_ros.examination.record import TactileRecord
from palpation_ros.examiner.config import ExaminerConfig
from palpation_ros.examiner.map import MapState, SurveyMap
from palpation_ros.examiner.palpations import Indentation, Touch, touch_path
from palpation_ros.examiner.planning import (choose_presses, feasible_centres, grid_presses, interleaving_angle_rad,
                                             line_axis, nearest_first, reachable_cells, rotate, straddle,
                                             survey_lines, taxel_reach, unresolved)
from palpation_ros.examiner.report import ExaminerReport
from palpation_ros.examiner.surface import SurveyedSurface
from palpation_ros.geometry import quaternion_from_matrix
from palpation_ros.phantoms.phantom import Phantom
from palpation_ros.sensors.depth_camera import CameraConfig
from palpation_ros.sensors.tactile import TactileConfig
from palpation_ros.topics import PHANTOM_FRAME, WORLD_FRAME

STRATEGIES = ("adaptive", "learned", "grid")


@dataclasses.dataclass(frozen=True)
class LearnedPath:
    """The learned path rolled out once (the learned-on phantom's frame), to be carried onto each surface."""

    xyz_m: np.ndarray
    period_s: float
    learned_on: str


def roll_out_learned_path(config: ExaminerConfig, work_dir: str | Path, pad_size_m: np.ndarray) -> LearnedPath:
    """Roll the model out from the first window of a fresh demonstration (``learned_demo_seed``, a
    seed it never saw, on ``learned_demo_phantom``), as ``palpation replay`` does; the demonstration
    is recorded into ``work_dir``."""
    from palpation_ros.learning.dataset import read_demonstration
    from palpation_ros.learning.demonstrations import record_demonstration
    from palpation_ros.learning.path import load_model_file, model_phantom
    from palpation_ros.learning.surface import carry_path

    model_file = Path(config.learned_model)
    if not model_file.is_absolute():
        model_file = config_dir().parent / model_file
    models, blob = load_model_file(model_file)
    model = next(iter(models.values()))
    bag = record_demonstration(Path(work_dir) / f"demo_{config.learned_demo_seed:03d}",
                               config.learned_demo_phantom, seed=config.learned_demo_seed,
                               duration_s=config.learned_demo_s)
    demo = read_demonstration(bag)
    learned_on = Phantom.load(model_phantom(blob))
    window = carry_path(demo.xyz_m[:model.window], Phantom.load(demo.phantom), learned_on, pad_size_m)
    return LearnedPath(model.rollout(window, int(blob["path_points"])), model.period_s, learned_on.name)


# -- what the examination asks of whatever executes its paths --------------------------------------
@dataclasses.dataclass(frozen=True)
class PathRequest:
    """One path for the follower's replay mode, as a nav_msgs/Path carries it (``ros/messages.path_msg``):
    poses in ``frame_id`` (world or phantom), quaternions xyzw (all zero: keep the pad's orientation)
    and times (s from the first pose). The rig and the follower node both make it a ``TimedPath``
    with ``modes.requested_path`` over the surveyed surface (``timed``), so the two execute the same."""

    frame_id: str
    positions_m: np.ndarray
    quaternions_xyzw: np.ndarray
    times_s: np.ndarray

    @classmethod
    def from_timed(cls, path: TimedPath) -> "PathRequest":
        return cls(WORLD_FRAME, path.positions_m, np.array([quaternion_from_matrix(r) for r in path.rotations]),
                   path.times_s)

    def timed(self, replay: ReplayConfig, surface: SurveyedSurface, pad_rotation: np.ndarray) -> TimedPath:
        return requested_path(self.frame_id, self.positions_m, self.quaternions_xyzw, self.times_s, 0.0, 0.0,
                              replay, surface, pad_rotation)


class Examination:
    """One examination's plan and map, whatever executes its paths (the rig: ``Examiner``; the graph:
    nodes/examiner.py). ``palpate(strategy)`` is a generator: it yields each ``PathRequest`` and is
    sent back what executing it gave (a ``ReplayRun``: the skin's readings with the pad's pose, the
    force and whether the path pressed at each, the replay's end state); ``report`` when it stops.

    ``clock()`` gives the executor's time (s), ``pad_position()`` the pad's world position now.
    ``streamed``: the executor hands the readings to ``feel`` as they come (the graph's examiner, so
    the map is up to date when a path ends), and a run's record is not added again."""

    def __init__(self, surface: SurveyedSurface, pad, tactile: TactileConfig, examination: ExaminationConfig,
                 map_config: StiffnessMapConfig, config: ExaminerConfig, force_target_n: float,
                 clock: Callable[[], float], pad_position: Callable[[], np.ndarray], streamed: bool = False):
        self.surface, self.pad, self.config, self.examination = surface, pad, config, examination
        self.force_target_n, self.clock, self.pad_position = force_target_n, clock, pad_position
        self.streamed = streamed
        self.map = SurveyMap(surface, pad, tactile, examination, map_config)
        self.line = line_axis(surface)
        self.pad_x = self.line   # the grid's and the learned path's pad: along the lines
        self.indentation = Indentation(config.initial_strain)
        self.start_s = clock()
        self.records: list[TactileRecord] = []
        self.state, self.reason = "done", ""
        self.max_force_n, self.presses, self.slides = 0.0, 0, 0
        self.readings, self.planning_s = 0, 0.0

    @property
    def elapsed_s(self) -> float:
        return self.clock() - self.start_s

    def palpate(self, strategy: str, learned: LearnedPath | None = None) -> Generator[PathRequest, object, None]:
        if strategy not in STRATEGIES:
            raise ValueError(f"unknown strategy '{strategy}'; choose one of {', '.join(STRATEGIES)}")
        if strategy == "learned" and learned is None:
            raise ValueError("the learned strategy needs the rolled-out path (roll_out_learned_path)")
        if strategy == "grid":
            presses, _ = grid_presses(self.surface, self.pad, self.line, self.config.candidate_step_m)
            yield from self._touches(presses)
        elif strategy == "learned":
            yield from self._learned(learned)
        else:
            yield from self._adaptive()

    def _execute(self, request: PathRequest) -> Generator[PathRequest, object, bool]:
        run = yield request
        self.records.append(run.record)
        self.max_force_n = max(self.max_force_n, run.max_force_n, float(run.force_n.max(initial=0.0)))
        if not self.streamed:
            self.feel(run.record)
        if run.state != "done":
            self.state, self.reason = run.state, run.reason
            return False
        self._learn_indentation(run)
        return True

    def feel(self, record: TactileRecord) -> None:
        """Readings (world poses) into the map."""
        started = time.perf_counter()
        self.readings += self.map.add(record)
        self.planning_s += time.perf_counter() - started

    def _learn_indentation(self, run) -> None:
        """The indentation the regulation settled at on the held, steady readings at the target force."""
        record = run.record
        if not len(record.time_s):
            return
        position, _, velocity = record.pad_in(self.surface)
        target = self.force_target_n
        steady = (run.pressing & (np.abs(run.force_n - target) < 0.1 * target)
                  & (np.linalg.norm(velocity, axis=1) < 0.002))
        if steady.any():
            fields = self.surface.sample_fields(position[steady, :2])
            self.indentation.observe((fields[0] - position[steady, 2]) * fields[3], fields[5])

    def _touches(self, touches: list[Touch]) -> Generator[PathRequest, object, bool]:
        if not touches:
            return True
        here = self.surface.to_phantom(self.pad_position())
        path = touch_path(self.surface, touches, here, self.pad_x, self.config.motion, self.indentation)
        self.presses += sum(t.kind == "press" for t in touches)
        self.slides += sum(t.kind == "slide" for t in touches)
        return (yield from self._execute(PathRequest.from_timed(path)))

    def _learned(self, learned: LearnedPath) -> Generator[PathRequest, object, bool]:
        from palpation_ros.learning.surface import onto_surface, to_surface

        xyz = onto_surface(self.surface, self.pad.size_m,
                           to_surface(Phantom.load(learned.learned_on), self.pad.size_m, learned.xyz_m))
        return (yield from self._execute(PathRequest(PHANTOM_FRAME, xyz, np.zeros((len(xyz), 4)),
                                                     np.arange(len(xyz)) * learned.period_s)))

    def map_state(self) -> MapState:
        started = time.perf_counter()
        state = self.map.state()
        self.planning_s += time.perf_counter() - started
        return state

    def _adaptive(self) -> Generator[PathRequest, object, None]:
        """The coarse pass, then rounds of presses where the straddle is largest over the unresolved
        cells, until none is left, the time budget is spent or ``max_presses`` were made."""
        cfg = self.config
        step = cfg.candidate_step_m
        self.pad_x = rotate(self.line, interleaving_angle_rad(self.pad))
        if not (yield from self._touches(survey_lines(self.surface, self.pad, self.line, self.pad_x, step,
                                                       cfg.pad_overhang_m))):
            return
        candidates = feasible_centres(self.surface, self.pad.size_m, self.pad_x, step, cfg.pad_overhang_m)
        reachable = None
        min_area = self.examination.min_inclusion_area_m2
        while self.presses < cfg.max_presses and self.elapsed_s < cfg.time_budget_s and len(candidates):
            state = self.map_state()
            started = time.perf_counter()
            if reachable is None:
                reachable = reachable_cells(state.grid, candidates, self.pad, self.pad_x)
            open_cells = unresolved(state, cfg, reachable, min_area)
            if not open_cells.any():
                break
            score = np.where(open_cells, np.clip(straddle(state, cfg.straddle_beta), 0.0, None), 0.0)
            chosen = choose_presses(state, candidates, score, self.pad.size_m, self.pad_x,
                                    min(cfg.presses_per_round, cfg.max_presses - self.presses))
            # A press is planned to settle the cells under its taxels. Where it does not (a cap's rim the
            # pad's edge does not sink into), another one there would not either: they are taken out.
            if chosen:
                reachable &= ~taxel_reach(state.grid, np.array(chosen), self.pad, self.pad_x)
            chosen = nearest_first(chosen, self.surface.to_phantom(self.pad_position())[:2])
            self.planning_s += time.perf_counter() - started
            if not chosen or not (yield from self._touches([Touch(xy) for xy in chosen])):
                break

    def report(self, strategy: str) -> ExaminerReport:
        state = self.map_state()
        record = _concatenate(self.records)
        grid = state.grid
        position, rotation, _ = record.pad_in(self.surface)
        covered = covered_cells(grid, self.pad, position, rotation, record.normal_n,
                                self.examination.contact_threshold_n)
        coverage = float((covered * grid.cell_area_m2).sum() / grid.area_m2)
        candidates = feasible_centres(self.surface, self.pad.size_m, self.pad_x, self.config.candidate_step_m,
                                      self.config.pad_overhang_m if strategy == "adaptive" else 0.0)
        reachable = reachable_cells(grid, candidates, self.pad, self.pad_x)
        open_cells = unresolved(state, self.config, reachable, self.examination.min_inclusion_area_m2)
        open_share = float(open_cells.sum() / max(1, reachable.sum()))
        time_s = self.elapsed_s - self.config.settle_s if self.records else 0.0
        return ExaminerReport(self.surface.name, strategy, self.state, self.reason, state.inclusions, coverage,
                              time_s, self.presses, self.slides, contacts(record), self.max_force_n, self.readings,
                              open_share, self.planning_s)


# -- the examination in the lockstep rig -----------------------------------------------------------
class Examiner:
    """One examination of ``phantom`` in the lockstep replay rig (module docstring); ``run(strategy)``."""

    def __init__(self, phantom: str | Path | Phantom, config: ExaminerConfig | None = None,
                 params_file: str | Path | None = None, seed: int = 0,
                 examination: ExaminationConfig | None = None, map_config: StiffnessMapConfig | None = None):
        from palpation_ros.sim.replay import ReplayRig

        self.config = config or ExaminerConfig.load()
        self.phantom = phantom if isinstance(phantom, Phantom) else Phantom.load(phantom)
        sections = read_params_file(params_file)
        self.rig = ReplayRig(self.phantom, params_file, seed, overrides={"replay_follow_surface": True})
        self.pad = self.rig.pad
        self.examination = examination or ExaminationConfig.load()
        self.map_config = map_config or StiffnessMapConfig.load()
        self.tactile = TactileConfig.from_params(node_params(sections, "tactile_sensor"))
        self.camera = CameraConfig.from_params(node_params(sections, "follower_arm"))

    def close(self) -> None:
        self.rig.close()

    def __enter__(self) -> "Examiner":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def survey(self) -> SurveyedSurface:
        """The wrist camera's picture, as the surface the examination plans on (the phantom frame is
        the registration the graph's tf gives; everything else is the cloud's)."""
        points, _ = self.rig.arm.scan_phantom(self.camera)
        return SurveyedSurface.from_config(points, self.phantom.position_m, self.phantom.rotation, self.config,
                                           name=self.phantom.name)

    def run(self, strategy: str, learned: LearnedPath | None = None) -> ExaminerReport:
        rig = self.rig
        rig.arm.sim.reset(rig.arm.sim.model.ready_q)
        surface = self.survey()
        examination = Examination(surface, self.pad, self.tactile, self.examination, self.map_config, self.config,
                                  rig.config.replay_force_target_n, lambda: rig.now_s,
                                  lambda: rig.arm.observe().position)
        steps = examination.palpate(strategy, learned)
        try:
            request = next(steps)
            while True:
                path = request.timed(rig.config, surface, rig.arm.observe().rotation)
                request = steps.send(rig.execute(path, self.config.settle_s))
        except StopIteration:
            pass
        return examination.report(strategy)


def contacts(record: TactileRecord, touch_n: float = 0.5, apart_s: float = 0.2) -> int:
    """Touch-downs in a record: the total normal force rising above ``touch_n`` after at least
    ``apart_s`` below it (a contact's flicker is not two)."""
    if not len(record.time_s):
        return 0
    touching = record.normal_n.sum(axis=1) > touch_n
    count, last_touch = 0, -np.inf
    for t, on in zip(record.time_s, touching):
        if on:
            if t - last_touch > apart_s:
                count += 1
            last_touch = t
    return count


def _concatenate(records: list[TactileRecord]) -> TactileRecord:
    if not records:
        raise ValueError("the examination made no run")
    fields = ("time_s", "readings", "pad_position_m", "pad_rotation", "pad_velocity_m_s")
    return TactileRecord(*(np.concatenate([getattr(r, name) for r in records]) for name in fields),
                         phantom=records[0].phantom)
