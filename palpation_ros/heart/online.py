"""The seed's online workflow (§4.5), what heart_motion_predictor runs per message (no rclpy).

:class:`SampleAssembler` joins the POI and the auxiliary points of one sample, which arrive as separate
PointStamped messages with the same stamp. :class:`OnlinePredictor` then, per sample:

1. **collects** the first ``train_samples`` (gaps of up to ``max_gap_fill_steps`` are filled by linear
   interpolation; a longer gap restarts the collection, as the models assume uniform sampling);
2. **trains** in a background thread: the settings (window, orders, TCN depth) chosen from the collected
   samples (``settings.choose``, kept in ``settings``), then ``training.train`` with a stop event; the
   samples that arrive meanwhile are queued, so the caller's callbacks never wait for the training;
3. the same thread builds the :class:`~palpation_ros.heart.streaming.StreamingPredictor` and warms it up
   on the training samples and the queue, then hands over: from then on each sample costs one streaming
   step and yields the prediction H steps ahead.

H = round(τ_total / Δt) (``latency.LatencyBudget``) with the measured inference time (the running mean
of the streaming steps) in place of the configured one, and ``interpolation_steps`` sample periods for a
follower that interpolates between targets, recomputed at every prediction. Each prediction
is checked against its sample when that arrives: ``rmse_mm()`` (and the hold-last baseline), the
seed's offline protocol run live.
"""
from __future__ import annotations

import math
import threading
import time

import numpy as np

from palpation_ros.heart.config import PredictorConfig
from palpation_ros.heart.latency import LatencyBudget
from palpation_ros.heart.training import train
from palpation_ros.heart.settings import Settings, choose
from palpation_ros.heart.streaming import GAP_TOLERANCE, Prediction, Sample, StreamingPredictor
from palpation_ros.nn.training import TrainingCancelled


class SampleAssembler:
    """Joins one POI and ``n_aux`` auxiliary points that carry the same stamp into a Sample.

    ``add(stamp_ns, index, xyz)`` with index 0 for the POI, k for auxiliary point k; returns the Sample once
    all its parts are in (None before). Parts of older stamps still incomplete then are dropped and
    counted in ``incomplete``: a lost message never blocks the newer samples; so are the oldest when more
    than ``MAX_PENDING`` stamps wait (a part that never comes, e.g. no auxiliary points published).
    """

    MAX_PENDING = 25  # stamps (1 s at 25 Hz)

    def __init__(self, n_aux: int):
        if n_aux < 0:
            raise ValueError(f"sample assembler: n_aux must be >= 0, got {n_aux}")
        self.n_aux = n_aux
        self.parts: dict[int, list] = {}
        self.incomplete = 0

    def add(self, stamp_ns: int, index: int, xyz) -> Sample | None:
        if not 0 <= index <= self.n_aux:
            raise ValueError(f"sample assembler: part {index} outside 0 … {self.n_aux}")
        parts = self.parts.setdefault(stamp_ns, [None] * (self.n_aux + 1))
        parts[index] = np.asarray(xyz, dtype=float)
        if any(p is None for p in parts):
            while len(self.parts) > self.MAX_PENDING:
                del self.parts[min(self.parts)]
                self.incomplete += 1
            return None
        del self.parts[stamp_ns]
        older = [s for s in self.parts if s < stamp_ns]
        for s in older:
            del self.parts[s]
        self.incomplete += len(older)
        aux = np.concatenate(parts[1:]) if self.n_aux else None
        return Sample(stamp_ns * 1e-9, parts[0], aux)


class OnlinePredictor:
    """Collect, train in the background, predict; see the module docstring.

    ``update(sample)`` returns the Prediction once the model is ready (None while collecting or
    training). ``dt_s`` is the nominal sample period of the stream.
    """

    def __init__(self, kind: str, cfg: PredictorConfig, dt_s: float, seed: int = 0):
        if not dt_s > 0:
            raise ValueError(f"online predictor: dt_s must be > 0, got {dt_s}")
        self.kind, self.cfg, self.dt_s, self.seed = kind, cfg, dt_s, seed
        self.state = "collecting"
        self.error = ""
        self.collected: list[np.ndarray] = []
        self.last_t: float | None = None
        self.queue: list[Sample] = []
        self.lock = threading.Lock()
        self.stop = threading.Event()
        self.thread: threading.Thread | None = None
        self.predictor: StreamingPredictor | None = None
        self.settings: Settings | None = None  # chosen from the collected samples when training starts
        self.train_s = math.nan
        self.epochs = 0
        self.stats = {"samples": 0, "collection_gaps": 0, "collection_filled": 0, "collection_restarts": 0,
                      "dropped": 0, "predictions": 0, "inference_s_mean": 0.0, "inference_s_max": 0.0}
        self.transport_s = 0.0  # set by the caller from what it measures over a link (heart.latency)
        self.horizon_steps = self.budget().horizon_steps(dt_s)
        # Each prediction is checked when its target sample arrives: sample index → (predicted, last POI)
        self.awaiting: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self.checked = {"count": 0, "prediction_sq_mm2": 0.0, "hold_last_sq_mm2": 0.0}

    # -- latency -----------------------------------------------------------------------------------
    def budget(self) -> LatencyBudget:
        measured = self.stats["inference_s_mean"] if self.stats["predictions"] else self.cfg.inference_s
        return LatencyBudget(self.cfg.sensing_delay_s, measured, self.cfg.ik_s, self.cfg.actuation_delay_s,
                             self.cfg.interpolation_steps * self.dt_s, self.transport_s)

    # -- collection --------------------------------------------------------------------------------
    def _vector(self, sample: Sample) -> np.ndarray:
        x = np.asarray(sample.poi_mm, dtype=float).reshape(-1)
        if sample.aux_mm is not None:
            x = np.concatenate([x, np.asarray(sample.aux_mm, dtype=float).reshape(-1)])
        return x

    def _collect(self, sample: Sample) -> None:
        x, t = self._vector(sample), float(sample.t_s)
        if not (math.isfinite(t) and np.isfinite(x).all()) or (self.last_t is not None and t <= self.last_t + 1e-9):
            self.stats["dropped"] += 1
            return
        if self.collected and x.shape != self.collected[-1].shape:
            raise ValueError(f"sample at t = {t}: {x.shape[0]} inputs, the earlier ones had "
                             f"{self.collected[-1].shape[0]}")
        if self.last_t is not None:
            steps = (t - self.last_t) / self.dt_s
            missing = max(0, int(round(steps)) - 1) if steps > 1 + GAP_TOLERANCE else 0
            if missing:
                self.stats["collection_gaps"] += 1
                if missing <= self.cfg.max_gap_fill_steps:
                    last = self.collected[-1]
                    self.collected += [last + (x - last) * k / (missing + 1) for k in range(1, missing + 1)]
                    self.stats["collection_filled"] += missing
                else:
                    self.stats["collection_restarts"] += 1
                    self.collected = []
        self.collected.append(x)
        self.last_t = t
        if len(self.collected) >= self.cfg.train_samples:
            self.state = "training"
            self.thread = threading.Thread(target=self._train, name="heart-training", daemon=True)
            self.thread.start()

    # -- training (background thread) --------------------------------------------------------------
    def _train(self) -> None:
        x = np.array(self.collected)
        try:
            start = time.perf_counter()

            def progress(epoch: int, loss: float) -> None:
                self.epochs = epoch + 1

            self.settings = choose(self.kind, x, self.dt_s, self.cfg)
            model = train(self.kind, x, self.settings.cfg, self.cfg.max_horizon_steps, seed=self.seed,
                          stop=self.stop, progress=progress)
            predictor = StreamingPredictor(model, self.dt_s, self.horizon_steps, self.cfg.max_gap_fill_steps)
            for k, row in enumerate(x):  # warm up on the training samples (uniform, at nominal times)
                predictor.update(Sample(self.last_t - (len(x) - 1 - k) * self.dt_s, row[:3],
                                        row[3:] if len(row) > 3 else None))
            self.train_s = time.perf_counter() - start
            while True:  # then on what arrived meanwhile, until the queue is empty: hand over
                with self.lock:
                    pending, self.queue = self.queue, []
                    if not pending:
                        self.predictor, self.state = predictor, "ready"
                        return
                for sample in pending:
                    predictor.update(sample)
        except TrainingCancelled:
            self.state, self.error = "failed", "stopped"
        except (ValueError, RuntimeError) as err:
            self.state, self.error = "failed", str(err)

    # -- per sample --------------------------------------------------------------------------------
    def update(self, sample: Sample) -> Prediction | None:
        self.stats["samples"] += 1
        with self.lock:
            if self.state == "collecting":
                self._collect(sample)
                return None
            if self.state != "ready":
                if self.state == "training":
                    self.queue.append(sample)
                return None
        prediction = self.predictor.update(sample)
        self._check(sample)
        if prediction.valid:
            index = int(round(sample.t_s / self.dt_s))
            self.awaiting[index + int(round(prediction.horizon_steps))] = (prediction.position_mm,
                                                                            np.asarray(sample.poi_mm, dtype=float))
            n = self.stats["predictions"] = self.stats["predictions"] + 1
            self.stats["inference_s_mean"] += (prediction.inference_s - self.stats["inference_s_mean"]) / n
            self.stats["inference_s_max"] = max(self.stats["inference_s_max"], prediction.inference_s)
            horizon = min(self.budget().horizon_steps(self.dt_s), self.predictor.model.max_horizon)
            if horizon != self.horizon_steps:
                self.horizon_steps = self.predictor.horizon_steps = horizon
        return prediction

    def _check(self, sample: Sample) -> None:
        """Score the predictions made for this sample (and forget those whose sample never came)."""
        index = int(round(sample.t_s / self.dt_s))
        made = self.awaiting.pop(index, None)
        for old in [i for i in self.awaiting if i < index]:
            del self.awaiting[old]
        if made is None or not np.isfinite(sample.poi_mm).all():
            return
        predicted, last = made
        truth = np.asarray(sample.poi_mm, dtype=float)
        self.checked["count"] += 1
        self.checked["prediction_sq_mm2"] += float(np.sum((predicted - truth) ** 2))
        self.checked["hold_last_sq_mm2"] += float(np.sum((last - truth) ** 2))

    def rmse_mm(self) -> tuple[float, float]:
        """(prediction, hold-last) 3D RMSE (mm) of the predictions checked so far against their samples."""
        n = self.checked["count"]
        if not n:
            return math.nan, math.nan
        return math.sqrt(self.checked["prediction_sq_mm2"] / n), math.sqrt(self.checked["hold_last_sq_mm2"] / n)

    @property
    def stream_stats(self) -> dict:
        """The streaming predictor's counters (gaps, resets, drops after training started); {} before."""
        return dict(self.predictor.stats) if self.predictor is not None else {}

    def close(self, timeout_s: float = 5.0) -> None:
        """Stop a running training (between epochs) and wait for its thread."""
        self.stop.set()
        if self.thread is not None:
            self.thread.join(timeout_s)
