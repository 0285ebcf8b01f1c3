"""heart_motion_predictor: the seed's online workflow on /heart/poi (``palpation_ros/heart/online.py``).

Collects ``train_samples`` (600) samples, chooses the settings (window, AR/VAR order, TCN depth) from them
(``heart/settings.py``; logged, and in /diagnostics), trains ``model`` (ar | var | fourier | lstm | tcn,
config/heart.yaml) in a background thread while its callbacks keep taking samples, then publishes for each new sample the POI
predicted H steps ahead on ``/heart/poi_predicted`` (PointStamped, mm, reliable; **stamped with the time
it is predicted for**, the sample's stamp + H·Δt). H = round(τ_total / Δt) from the latency budget
with its own measured inference time and ``interpolation_steps`` for the follower (``heart/latency.py``).
When the scenario is split over two sites it runs at the console, away from the source and the
follower: ``clock_offset_from`` names the site link's status in /diagnostics (``console_link``),
whose clock offset turns the samples' stamps into their measured time over the link, and H then
covers that way and the predictions' way back (``transport_ms``; unknown until the offset is).

With ``use_aux`` (and a model other than AR) each sample is the POI and ``aux_points`` auxiliary points
from /heart/aux1 … /heart/auxK, joined by stamp. Gaps in the stream are filled (short) or reset the
predictor (long); both are counted and logged.

/diagnostics: model, state (collecting | training | ready | failed), H and the latency budget, the
inference time, the end-to-end latency sample stamp → prediction published, the live 3D RMSE of the
predictions against the samples they predicted (and of holding the last sample), the gaps, and per state
(collecting, training, ready) the longest interval between two input callbacks, the longest callback and
the delay sample stamp → callback (what training costs the callbacks shows as the training values); the same
as a ``result:`` log line at shutdown.
"""
import math
import sys
import time

from geometry_msgs.msg import PointStamped

from palpation_ros.heart.config import PredictorConfig
from palpation_ros.heart.latency import LinkTransport
from palpation_ros.heart.online import OnlinePredictor, SampleAssembler
from palpation_ros.ros.diagnostics import (ERROR, OK, WARN, CountingPublisher, Diagnostics, InputMonitor,
                                           PeerClockOffset)
from palpation_ros.ros.messages import point_msg, read_point, stamp_ns
from palpation_ros.ros.node import PalpationNode
from palpation_ros.ros.params import ConfigParameters, declare
from palpation_ros.ros.process import main_for
from palpation_ros.ros.qos import SAMPLES_QOS


class HeartMotionPredictorNode(PalpationNode):
    def __init__(self):
        super().__init__("heart_motion_predictor")
        self.cfg = ConfigParameters(self, PredictorConfig, {"train_samples": (10, 100000)}).config
        aux_points = declare(self, "aux_points", 3, "auxiliary-point topics /heart/aux1 … to join (with use_aux)",
                             0, 16)
        rate_hz = declare(self, "rate_hz", 25.0, "nominal rate of /heart/poi (Hz)", 1.0, 1000.0)
        threads = declare(self, "torch_threads", 1, "torch threads for training the networks", 1, 64)
        if self.cfg.model in ("lstm", "tcn"):
            import torch
            torch.set_num_threads(threads)
            # The training thread holds the GIL between torch kernels; a waiting callback gets it after the
            # switch interval (5 ms by default). 1 ms: a 40 ms-periodic loop woke 3.7 ms late on average
            # instead of 6.4 ms (p99 46 ms instead of 61) while a TCN trained, on this loaded machine.
            sys.setswitchinterval(0.001)
        n_aux = aux_points if self.cfg.use_aux and self.cfg.model != "ar" else 0
        self.assembler = SampleAssembler(n_aux)
        self.online = OnlinePredictor(self.cfg.model, self.cfg, 1.0 / rate_hz, seed=self.cfg.seed)
        self.poi = InputMonitor("heart_poi", rate_hz)
        self.e2e = InputMonitor("poi_to_prediction", rate_hz)  # stamp → published: sensing + transport + inference
        self.create_subscription(PointStamped, "/heart/poi", lambda msg: self.receive(msg, 0), SAMPLES_QOS)
        for k in range(1, n_aux + 1):
            self.create_subscription(PointStamped, f"/heart/aux{k}", lambda msg, k=k: self.receive(msg, k), SAMPLES_QOS)
        self.publisher = CountingPublisher(self, PointStamped, "/heart/poi_predicted", SAMPLES_QOS)
        self.link_status = declare(self, "clock_offset_from", "",
                                   "the site link's /diagnostics status giving the source's clock offset "
                                   "('' = the source shares this host's clock and no link is in the way)")
        self.transport = LinkTransport()
        self.source_clock = PeerClockOffset(self, self.link_status)  # the source's clock ahead of ours
        self.last_poi_s = None
        self.gap_s_max = {"collecting": 0.0, "training": 0.0, "ready": 0.0}
        # stamp → callback: samples, samples with a known clock offset, their sum and max (s)
        self.arrival_s = {state: [0, 0, 0.0, 0.0] for state in self.gap_s_max}
        self.callback_s_max = {"collecting": 0.0, "training": 0.0, "ready": 0.0}
        self.rejected = 0
        self.reported_state = self.online.state
        self.diagnostics = Diagnostics(self, [self.poi, self.e2e])
        self.diagnostics.extra = self.report
        self.diagnostics.level_check = self.level
        self.get_logger().info(f"model {self.cfg.model}: collecting {self.cfg.train_samples} samples "
                               f"({n_aux} auxiliary point(s)), then training in the background")

    def receive(self, msg: PointStamped, index: int) -> None:
        start = time.perf_counter()
        state = self.online.state
        if index == 0:
            now = time.time()
            if self.last_poi_s is not None and state in self.gap_s_max:
                self.gap_s_max[state] = max(self.gap_s_max[state], now - self.last_poi_s)
            self.last_poi_s = now
            stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
            offset = self.source_clock.offset_s  # None while unknown: no latency figure then
            self.poi.received(stamp, offset)
            if self.link_status:
                self.transport.add(now, stamp, offset)
                self.online.transport_s = self.transport.transport_s() or 0.0
            if state in self.arrival_s:
                arrival = self.arrival_s[state]
                arrival[0] += 1
                if offset is not None:
                    arrival[1] += 1
                    arrival[2] += now - (stamp - offset)
                    arrival[3] = max(arrival[3], now - (stamp - offset))
        try:
            sample = self.assembler.add(stamp_ns(msg.header), index, read_point(msg))
        except ValueError as err:
            self.rejected += 1
            self.get_logger().warn(f"ignored a heart point: {err}", throttle_duration_sec=1.0)
            return
        if sample is not None:
            try:
                prediction = self.online.update(sample)
            except ValueError as err:
                self.rejected += 1
                self.get_logger().warn(f"ignored a heart sample: {err}", throttle_duration_sec=1.0)
                prediction = None
            if prediction is not None:
                if prediction.missing_samples:
                    self.get_logger().warn(f"gap of {prediction.missing_samples} sample(s) before t = "
                                           f"{prediction.t_s:.3f}: {prediction.status}")
                if prediction.valid:
                    self.publisher.publish(point_msg(prediction.target_t_s, prediction.position_mm,
                                                     msg.header.frame_id))
                    self.e2e.received(sample.t_s, self.source_clock.offset_s)
        if self.online.state != self.reported_state:
            self.reported_state = self.online.state
            self.get_logger().info(self.state_text())
            if self.online.state == "ready" and self.online.settings is not None:
                self.get_logger().info("settings from the training samples: " + "; ".join(self.online.settings.reasons))
        if state in self.callback_s_max:
            self.callback_s_max[state] = max(self.callback_s_max[state], time.perf_counter() - start)

    def state_text(self) -> str:
        o = self.online
        if o.state == "collecting":
            return f"collecting {len(o.collected)} / {self.cfg.train_samples} samples"
        if o.state == "training":
            return f"training {self.cfg.model} in the background (epoch {o.epochs})"
        if o.state == "failed":
            return f"training failed: {o.error}"
        return (f"ready: {self.cfg.model} trained in {o.train_s:.1f} s, predicting H = {o.horizon_steps} steps "
                f"({1e3 * o.horizon_steps * o.dt_s:.0f} ms) ahead")

    def level(self) -> tuple[int, str]:
        state = self.online.state
        if state == "collecting" and not self.online.collected and self.assembler.incomplete:
            return WARN, (f"{self.assembler.incomplete} samples incomplete: POIs arrive without all "
                          f"{self.assembler.n_aux} auxiliary points (/heart/aux1 …; or set use_aux false)")
        return (OK if state == "ready" else ERROR if state == "failed" else WARN), self.state_text()

    def report(self) -> list[tuple[str, str]]:
        o = self.online
        budget = o.budget()
        stream = o.stream_stats
        ms = lambda s: f"{1e3 * s:.3f}" if math.isfinite(s) else "nan"
        rmse, hold = o.rmse_mm()
        return [("model", self.cfg.model), ("state", o.state), ("horizon_steps", str(o.horizon_steps)),
                ("prediction_rmse_mm", f"{rmse:.3f}"), ("hold_last_rmse_mm", f"{hold:.3f}"),
                ("predictions_checked", str(o.checked["count"])),
                ("fractional_horizon_steps", f"{budget.fractional_horizon(o.dt_s):.3f}"),
                ("latency_budget_ms", f"{1e3 * budget.total_s:.2f} = sensing {ms(budget.sensing_s)} + inference "
                                      f"{ms(budget.inference_s)} + ik {ms(budget.ik_s)} + actuation "
                                      f"{ms(budget.actuation_s)} + interpolation {ms(budget.interpolation_s)} + "
                                      f"transport {ms(budget.transport_s)}"),
                ("transport_ms", "none (no link)" if not self.link_status else
                 "unknown (clock offset unknown)" if self.transport.transport_s() is None else
                 ms(self.transport.transport_s())),
                ("inference_ms_mean", ms(o.stats["inference_s_mean"])), ("inference_ms_max", ms(o.stats["inference_s_max"])),
                ("predictions", str(o.stats["predictions"])), ("training_s", f"{o.train_s:.2f}"),
                ("training_epochs", str(o.epochs)), ("samples_collected", str(len(o.collected))),
                ("settings", "not chosen yet" if o.settings is None else
                 f"window {o.settings.cfg.window_steps} / ar order {o.settings.cfg.ar_order} / var order "
                 f"{o.settings.cfg.var_order} / components "
                 + (" + ".join(f"{c.period_s:.2f} s" for c in o.settings.components) or "none")),
                ("gaps", str(o.stats["collection_gaps"] + stream.get("gaps", 0))),
                ("gap_filled_samples", str(o.stats["collection_filled"] + stream.get("filled_samples", 0))),
                ("gap_resets", str(o.stats["collection_restarts"] + stream.get("resets", 0))),
                ("dropped_samples", str(o.stats["dropped"] + stream.get("dropped_nan", 0)
                                        + stream.get("dropped_out_of_order", 0))),
                ("incomplete_samples", str(self.assembler.incomplete)), ("rejected_points", str(self.rejected))] + [
                (f"input_gap_ms_max_{state}", ms(gap)) for state, gap in self.gap_s_max.items()] + [
                (f"callback_ms_max_{state}", ms(dur)) for state, dur in self.callback_s_max.items()] + [
                (f"arrival_ms_{state}", f"mean {ms(a[2] / a[1]) if a[1] else 'nan'} max {ms(a[3])}")
                for state, a in self.arrival_s.items()] + [
                (f"samples_while_{state}", str(a[0])) for state, a in self.arrival_s.items()]

    def close(self) -> None:
        self.get_logger().info("result: " + ", ".join(f"{k}={v}" for k, v in self.report()))
        self.online.close()


def main(args=None):
    main_for(HeartMotionPredictorNode, args)


if __name__ == "__main__":
    main()
