"""Heart-motion parameters: the ``heart_motion_predictor`` and ``follower_arm`` sections of config/heart.yaml."""
from __future__ import annotations

import dataclasses
from pathlib import Path

from palpation_ros.config import check_positive, config_dir, from_params, node_params, read_params_file

PARAMS_FILE = "heart.yaml"
# "hold" predicts nothing: the newest sample for every horizon (the no-prediction baseline, and what a
# console relaying the motion over a link without prediction sends back).
MODELS = ("ar", "var", "fourier", "lstm", "tcn", "hold")


@dataclasses.dataclass(frozen=True)
class PredictorConfig:
    model: str = "var"
    train_samples: int = 600
    use_aux: bool = True
    predict_increment: bool = True
    var_multistep: str = "recursive"
    lstm_multistep: str = "direct"
    tcn_multistep: str = "recursive"
    max_horizon_steps: int = 20
    validation_fraction: float = 0.1
    seed: int = 0
    # Settings from the data (heart/settings.py): bounds and rules; the three values below them are the
    # defaults when choose_settings is off or the training part shows no component.
    choose_settings: bool = True
    component_share_min: float = 0.05
    window_periods: float = 1.0
    window_steps_min: int = 16
    window_steps_max: int = 160
    order_min: int = 4
    order_max: int = 160
    order_periods: tuple = (0.5, 1.0, 1.5, 2.0)
    validation_folds: int = 3
    ar_order: int = 20
    var_order: int = 35
    # fourier: its components' frequencies (cycles per sample; 0 = none) and the horizon it is picked
    # at, set by the settings chooser.
    fourier_breathing_cycles_per_step: float = 0.0
    fourier_beat_cycles_per_step: float = 0.0
    selection_horizon_steps: int = 4
    var_ridges: tuple = (0.01, 0.1, 1.0, 10.0, 100.0)
    window_steps: int = 35
    lstm_hidden: int = 600
    lstm_layers: int = 2
    lstm_lr: float = 0.01
    lstm_weight_decay: float = 1e-6
    lstm_max_epochs: int = 60
    lstm_patience: int = 10
    tcn_channels: int = 64
    tcn_kernel: int = 3
    tcn_dilations: tuple = (1, 2, 4, 8)
    tcn_dropout: float = 0.05
    tcn_lr: float = 1e-3
    tcn_batch: int = 128
    tcn_max_epochs: int = 150
    tcn_patience: int = 10
    sensing_delay_s: float = 0.019
    inference_s: float = 0.0011
    ik_s: float = 0.0033
    actuation_delay_s: float = 0.136
    max_gap_fill_steps: int = 3
    interpolation_steps: int = 0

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

    track_actuation_delay_s: float = 0.136
    track_stiffness_n_per_m: float = 25000.0
    track_damping_ns_per_m: float = 400.0
    track_rotational_stiffness_nm_per_rad: float = 100.0
    track_rotational_damping_nms_per_rad: float = 5.0
    track_nullspace_stiffness_nm_per_rad: float = 10.0
    track_nullspace_damping_nms_per_rad: float = 2.0
    track_offset_above_ready_m: float = 0.0
    track_target_timeout_s: float = 0.1     # targets further apart are held, not interpolated (s)
    track_score_after_s: float = 0.0        # score the tracking from this long after the first true POI (s)
    track_score_for_s: float = 1e9          # … for this long (s)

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
