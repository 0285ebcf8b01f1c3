# ROS 2 params file for beating-heart motion prediction (seed 001; issue 5). The offline library
# (`palpation heart eval|compensate`, palpation_ros/heart/) reads these same sections, so a value here
# means the same thing for the heart_motion_predictor, heart_motion_source and follower_arm (track mode) nodes.
# Units are in the names: s, mm, Hz; "_steps" are samples of the heart-motion stream (25 Hz).
heart_motion_predictor:
  ros__parameters:
    model: var                       # ar | var | fourier | lstm | tcn (var = least squares on POI + APs; the best measured)
    train_samples: 600               # the seed's online workflow: collect N samples, then train
    use_aux: true                    # feed the auxiliary points as extra inputs (ST-LSTM: they help)
    predict_increment: true          # learn x[t+h] - x[t], not x[t+h]: the residual is what is hard
    # Multi-step: direct (one output per horizon, one pass) | recursive (predict the next sample of every
    # input and feed it back; AR is always recursive). Recursive was better for the VAR and the TCN on
    # the phantom data; the LSTM stays direct, as a recursive rollout of a 2 × 600 LSTM costs H passes.
    var_multistep: recursive
    lstm_multistep: direct
    tcn_multistep: recursive
    max_horizon_steps: 20            # the longest horizon a model is trained for
    validation_fraction: 0.1         # the last 10 % of the training samples pick the epoch / ridge
    seed: 0
    # Settings from the data (palpation_ros/heart/settings.py): chosen per recording from its training part
    # alone, so none is tuned here to one recording (seed 001 hand-set a window of 35 for its phantom, 50
    # in vivo). A spectral peak holding >= component_share_min of the training POI's power is a component;
    # the networks' window covers window_periods periods of the slowest one (within the window bounds; the
    # TCN gets the fewest dilation levels 1, 2, 4, ... that cover it); AR and VAR orders are picked from
    # order_periods multiples of each component's period (within the order bounds) at the compensation
    # horizon on the last validation_folds blocks of validation_fraction (each predicted by a fit on what
    # precedes it: on generator seeds 0-49 at H = 4 one 60-sample block picked VAR orders worse than a
    # fixed 35, 0.375 against 0.359 mm, three better, 0.354; docs/heart.md); the VAR's ridge from var_ridges and the networks' epochs (early stop,
    # up to *_max_epochs) on that same validation part. With choose_settings false, or no component, the
    # dataclass defaults (window 35, AR 20, VAR 35) hold.
    choose_settings: true
    component_share_min: 0.05
    window_periods: 1.0
    window_steps_min: 16
    window_steps_max: 160
    order_min: 4
    order_max: 160
    order_periods: [0.5, 1.0, 1.5, 2.0]
    validation_folds: 3
    # AR (seed Algorithm 1): per-axis least squares on the POI alone, recursive multi-step.
    # VAR: one least-squares solve on the last var_order samples of every point (features standardised,
    # so the ridge is unitless).
    var_ridges: [0.01, 0.1, 1.0, 10.0, 100.0]
    # fourier: the dual time-varying Fourier series (breathing and the beat at the training part's
    # frequencies, coefficients followed by a Kalman filter; heart/fourier.py).
    # LSTM (§3.3): 2 × 600, Adam 0.01, weight decay 1e-6, early stop 10. It is trained statefully on the
    # whole training sequence (truncated BPTT in window_steps chunks), so the carried hidden state of
    # the streaming predictor is the state it was trained with; the seed's batch of 256 windows does
    # not apply to one sequence.
    lstm_hidden: 600
    lstm_layers: 2
    lstm_lr: 0.01
    lstm_weight_decay: 1.0e-6
    lstm_max_epochs: 60              # a bound, as tcn_max_epochs
    lstm_patience: 10
    # TCN (§3.3): residual blocks of one causal dilated convolution each (Algorithm 3); tcn_dilations is
    # the default (receptive field 1 + (k-1)·Σd = 31), the chooser sets as many levels as the window needs.
    tcn_channels: 64
    tcn_kernel: 3
    tcn_dilations: [1, 2, 4, 8]
    tcn_dropout: 0.05
    tcn_lr: 0.001
    tcn_batch: 128
    tcn_max_epochs: 150              # a bound: early stopping on the validation part picks the epoch
    tcn_patience: 10
    # Latency budget (§4.4): H = round(τ_total / Δt). The seed's measured parts; the node replaces
    # inference_s with its own measurement.
    sensing_delay_s: 0.019           # stereo vision 18–20 ms
    inference_s: 0.0011
    ik_s: 0.0033
    actuation_delay_s: 0.136         # Elite EC63 response 132–140 ms
    # The follower's track mode interpolates between consecutive targets (by their stamps, the times they
    # are predicted for) rather than holding each for 40 ms; that reads the target path one sample behind
    # the newest, so the prediction must reach one sample further: H = round(199 ms / 40 ms) = 5. In
    # lockstep on the phantom data (VAR, tests/test_heart_graph.py) this tracks with 0.42 mm against 1.08 mm
    # holding H = 4 targets (2.75 mm without prediction).
    # 0 = the seed's budget (H = 4); `palpation heart compensate` reads the prediction path itself and
    # ignores it.
    interpolation_steps: 1
    # Streaming: a gap of up to this many missing samples is filled by linear interpolation when the
    # next sample arrives; a longer one resets the predictor, which warms up again.
    max_gap_fill_steps: 3

heart_motion_source:
  ros__parameters:
    data: realistic                  # a CSV, an MCAP bag, 'synthetic' or 'realistic[:SEED]' (palpation launch heart --data)
    rate_hz: 25.0                    # the generators' rate; files keep their own sample times
    generator_duration_s: 120.0      # 600 samples to train on, a TCN's training (≈ 45 s here), then tracking
    publish_aux: true                # /heart/aux1 … /heart/auxK (PointStamped, the POI's stamps)
    loop: false
    sensing_delay_s: 0.02            # the seed's §4.5.1 emulation uses 40 ms; its measured vision was 18–20 ms

follower_arm:
  ros__parameters:
    # track mode: the pad follows a target point (the POI mapped into the workspace).
    track_actuation_delay_s: 0.136   # emulated delay of a real arm between command and motion
    # Stiff (≈ 15 Hz on the pad) so the arm itself adds little lag: at 4000 N/m the arm alone lagged 1 mm RMS.
    track_stiffness_n_per_m: 25000.0
    track_damping_ns_per_m: 400.0
    track_rotational_stiffness_nm_per_rad: 100.0
    track_rotational_damping_nms_per_rad: 5.0
    track_nullspace_stiffness_nm_per_rad: 10.0
    track_nullspace_damping_nms_per_rad: 2.0
    track_offset_above_ready_m: 0.0  # where the POI's mean (first target, in the graph) sits relative to the ready pad pose
    track_target_timeout_s: 0.1      # targets further apart (a gap) are held, not interpolated; none for this long: WARN
    track_score_after_s: 0.0         # score the tracking against /heart/poi from this long after its first sample
    track_score_for_s: 1.0e+9        # … for this long
