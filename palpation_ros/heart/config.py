"""Heart-motion parameters: the ``heart_motion_predictor`` and ``follower_arm`` sections of config/heart.yaml."""
from __future__ import annotations

import dataclasses
from pathlib import Path

from palpation_ros.config import check_positive, config_dir, from_params, node_params, param, read_params_file

PARAMS_FILE = "heart.yaml"
# "hold" predicts nothing: the newest sample for every horizon (the no-prediction baseline, and what a
# console relaying the motion over a link without prediction sends back).
MODELS = ("ar", "var", "fourier", "lstm", "tcn", "hold")


@dataclasses.dataclass(frozen=True)
class PredictorConfig:
    model: str = param("var", "ar | var | fourier | lstm | tcn")
    train_samples: int = param(600, "samples collected before training (the seed's N = 600)")
    use_aux: bool = param(True, "feed the auxiliary points (/heart/aux<k>) as extra inputs")
    predict_increment: bool = param(True, "learn x[t+h] - x[t], not x[t+h]")
    var_multistep: str = param("recursive", "the VAR's multi-step prediction: direct (one output per horizon) or "
                                            "recursive (feed the next sample back)")
    lstm_multistep: str = param("direct", "the LSTM's multi-step prediction: direct or recursive")
    tcn_multistep: str = param("recursive", "the TCN's multi-step prediction: direct or recursive")
    max_horizon_steps: int = param(20, "the longest horizon the model is trained for (steps)")
    validation_fraction: float = param(0.1, "the last share of the training samples that picks the epoch, the ridge "
                                            "and the orders")
    seed: int = param(0, "seed of the networks' initialisation and training")
    # Settings from the data (heart/settings.py): bounds and rules; the three values below them are the
    # defaults when choose_settings is off or the training part shows no component.
    choose_settings: bool = param(True, "choose the window, the orders and the Fourier components from the training "
                                        "part (heart/settings.py)")
    component_share_min: float = param(0.05, "a spectral peak holding at least this share of the training POI's power "
                                             "is a component")
    window_periods: float = param(1.0, "the networks' window covers this many periods of the slowest component")
    window_steps_min: int = param(16, "the chosen window is at least this long (steps)")
    window_steps_max: int = param(160, "the chosen window is at most this long (steps)")
    order_min: int = param(4, "the chosen AR and VAR orders are at least this (steps)")
    order_max: int = param(160, "the chosen AR and VAR orders are at most this (steps)")
    order_periods: tuple = param((0.5, 1.0, 1.5, 2.0), "the AR and VAR orders tried: these multiples of each "
                                                       "component's period")
    validation_folds: int = param(3, "the orders are picked on this many last blocks of the validation share")
    ar_order: int = param(20, "AR order without chosen settings (steps)")
    var_order: int = param(35, "VAR order without chosen settings (steps)")
    # fourier: its components' frequencies (cycles per sample; 0 = none) and the horizon it is picked
    # at, set by the settings chooser.
    fourier_breathing_cycles_per_step: float = param(0.0, "fourier: the breathing component's frequency "
                                                          "(cycles per sample; 0 = none; set by the settings chooser)")
    fourier_beat_cycles_per_step: float = param(0.0, "fourier: the beat component's frequency "
                                                     "(cycles per sample; 0 = none; set by the settings chooser)")
    selection_horizon_steps: int = param(4, "the horizon the settings are picked at (steps)")
    var_ridges: tuple = param((0.01, 0.1, 1.0, 10.0, 100.0), "the VAR's ridge penalties tried "
                                                             "(features standardised: unitless)")
    window_steps: int = param(35, "the networks' input window without chosen settings (steps)")
    lstm_hidden: int = param(600, "LSTM hidden units per layer")
    lstm_layers: int = param(2, "LSTM layers")
    lstm_lr: float = param(0.01, "LSTM Adam learning rate")
    lstm_weight_decay: float = param(1e-6, "LSTM Adam weight decay")
    lstm_max_epochs: int = param(60, "LSTM training epochs at most (early stopping picks the epoch)")
    lstm_patience: int = param(10, "LSTM early stopping: epochs without improvement on the validation share")
    tcn_channels: int = param(64, "TCN channels per residual block")
    tcn_kernel: int = param(3, "TCN causal convolution kernel size")
    tcn_dilations: tuple = param((1, 2, 4, 8), "TCN dilations, one residual block each, without chosen settings")
    tcn_dropout: float = param(0.05, "TCN dropout")
    tcn_lr: float = param(1e-3, "TCN Adam learning rate")
    tcn_batch: int = param(128, "TCN training batch size")
    tcn_max_epochs: int = param(150, "TCN training epochs at most (early stopping picks the epoch)")
    tcn_patience: int = param(10, "TCN early stopping: epochs without improvement on the validation share")
    sensing_delay_s: float = param(0.019, "latency budget: sensing (s)")
    inference_s: float = param(0.0011, "latency budget: inference before it is measured (s)")
    ik_s: float = param(0.0033, "latency budget: inverse kinematics (s)")
    actuation_delay_s: float = param(0.136, "latency budget: the arm's actuation delay (s)")
    max_gap_fill_steps: int = param(3, "gaps of up to this many samples are interpolated; longer ones reset the "
                                       "predictor")
    interpolation_steps: int = param(0, "latency budget: samples the follower's target interpolation reads behind the "
                                        "newest (steps)")

    def __post_init__(self):
        where = "heart_motion_predictor"
        if self.model not in MODELS:
            raise ValueError(f"{where}: model must be one of {', '.join(MODELS)}, got {self.model!r}")
        for kind in ("var", "lstm", "tcn"):
            value = getattr(self, f"{kind}_multistep")
            if value not in ("direct", "recursive"):
                raise ValueError(f"{where}: {kind}_multistep must be 'direct' or 'recursive', got {value!r}")
        check_positive(where, train_samples=self.train_samples, max_horizon_steps=self.max_horizon_steps,
                       ar_order=self.ar_order, var_order=self.var_order, window_steps=self.window_steps,
                       lstm_hidden=self.lstm_hidden, lstm_layers=self.lstm_layers, lstm_lr=self.lstm_lr,
                       lstm_max_epochs=self.lstm_max_epochs, tcn_channels=self.tcn_channels,
                       tcn_kernel=self.tcn_kernel, tcn_lr=self.tcn_lr, tcn_batch=self.tcn_batch,
                       tcn_max_epochs=self.tcn_max_epochs, window_periods=self.window_periods,
                       window_steps_min=self.window_steps_min, order_min=self.order_min,
                       validation_folds=self.validation_folds)
        if self.window_steps_max < self.window_steps_min or self.order_max < self.order_min:
            raise ValueError(f"{where}: bounds must not be empty: window_steps {self.window_steps_min}–"
                             f"{self.window_steps_max}, order {self.order_min}–{self.order_max}")
        if not 0.0 < self.component_share_min < 1.0:
            raise ValueError(f"{where}: component_share_min must be in (0, 1), got {self.component_share_min}")
        if not self.order_periods or any(not m > 0 for m in self.order_periods):
            raise ValueError(f"{where}: order_periods must be positive multiples, got {self.order_periods}")
        if not 0.0 < self.validation_fraction < 0.5:
            raise ValueError(f"{where}: validation_fraction must be in (0, 0.5), got {self.validation_fraction}")
        if not 0.0 <= self.tcn_dropout < 1.0:
            raise ValueError(f"{where}: tcn_dropout must be in [0, 1), got {self.tcn_dropout}")
        if not self.tcn_dilations or any(int(d) < 1 for d in self.tcn_dilations):
            raise ValueError(f"{where}: tcn_dilations must be positive integers, got {self.tcn_dilations}")
        if self.tcn_receptive_field > self.window_steps:
            raise ValueError(f"{where}: the TCN's receptive field ({self.tcn_receptive_field} samples) exceeds "
                             f"window_steps ({self.window_steps}); streaming would not equal window inference")
        for name in ("sensing_delay_s", "inference_s", "ik_s", "actuation_delay_s", "max_gap_fill_steps",
                     "interpolation_steps"):
            if getattr(self, name) < 0:
                raise ValueError(f"{where}: {name} must be >= 0, got {getattr(self, name)}")

    @property
    def tcn_receptive_field(self) -> int:
        return 1 + (self.tcn_kernel - 1) * sum(int(d) for d in self.tcn_dilations)

    def multistep(self, kind: str) -> str:
        return "recursive" if kind == "ar" else getattr(self, f"{kind}_multistep")

    def replace(self, **changes) -> "PredictorConfig":
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_params(cls, params: dict) -> "PredictorConfig":
        return from_params(cls, params, "heart_motion_predictor")


@dataclasses.dataclass(frozen=True)
class TrackConfig:
    """follower_arm's track mode: Cartesian PD on the pad, with a real arm's actuation delay emulated."""

    track_actuation_delay_s: float = param(0.136, "emulated delay of a real arm between a command and its motion (s)")
    track_stiffness_n_per_m: float = param(25000.0, "Cartesian stiffness of the pad toward the target (N/m)")
    track_damping_ns_per_m: float = param(400.0, "Cartesian damping of the pad (N·s/m)")
    track_rotational_stiffness_nm_per_rad: float = param(100.0, "rotational stiffness of the pad (N·m/rad)")
    track_rotational_damping_nms_per_rad: float = param(5.0, "rotational damping of the pad (N·m·s/rad)")
    track_nullspace_stiffness_nm_per_rad: float = param(10.0, "null-space joint stiffness toward the rest posture "
                                                              "(N·m/rad)")
    track_nullspace_damping_nms_per_rad: float = param(2.0, "null-space joint damping (N·m·s/rad)")
    track_offset_above_ready_m: float = param(0.0, "the first target lands this far above the ready pad pose (m)")
    track_target_timeout_s: float = param(0.1, "targets further apart are not interpolated; none for this long: "
                                               "holding (s)")
    track_score_after_s: float = param(0.0, "score the tracking from this long after the first true POI (s)")
    track_score_for_s: float = param(1e9, "score the tracking for this long (s)")

    def __post_init__(self):
        check_positive("follower_arm track mode", track_stiffness_n_per_m=self.track_stiffness_n_per_m,
                       track_damping_ns_per_m=self.track_damping_ns_per_m,
                       track_target_timeout_s=self.track_target_timeout_s)
        if self.track_score_after_s < 0 or not self.track_score_for_s > 0:
            raise ValueError(f"follower_arm: track_score_after_s must be >= 0 and track_score_for_s > 0, got "
                             f"{self.track_score_after_s} and {self.track_score_for_s}")
        if self.track_actuation_delay_s < 0:
            raise ValueError(f"follower_arm: track_actuation_delay_s must be >= 0, got {self.track_actuation_delay_s}")

    @classmethod
    def from_params(cls, params: dict) -> "TrackConfig":
        return from_params(cls, params, "follower_arm track mode")

    @property
    def gains(self):
        """The Cartesian PD of ``control/cartesian.py`` (imported here: it pulls in pinocchio)."""
        from palpation_ros.control.cartesian import CartesianGains

        return CartesianGains(self.track_stiffness_n_per_m, self.track_damping_ns_per_m,
                              self.track_rotational_stiffness_nm_per_rad, self.track_rotational_damping_nms_per_rad,
                              self.track_nullspace_stiffness_nm_per_rad, self.track_nullspace_damping_nms_per_rad)


def load_configs(path: str | Path | None = None) -> tuple[PredictorConfig, TrackConfig, dict]:
    """(predictor, track, source params) from a heart params file (default config/heart.yaml)."""
    sections = read_params_file(Path(path) if path is not None else config_dir() / PARAMS_FILE)
    predictor = from_params(PredictorConfig, node_params(sections, "heart_motion_predictor"), "heart_motion_predictor")
    track = from_params(TrackConfig, node_params(sections, "follower_arm"), "follower_arm")
    return predictor, track, node_params(sections, "heart_motion_source")
