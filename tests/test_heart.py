"""Heart-motion prediction (issue 5): real torch, tiny networks where size does not matter."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from palpation_ros.heart import data, linear, networks, training
from palpation_ros.heart.config import PredictorConfig, load_configs
from palpation_ros.heart.latency import LatencyBudget, horizon_steps, interpolate_horizon
from palpation_ros.heart.streaming import Sample, StreamingPredictor
from palpation_ros.nn.stream import TCNStream
from palpation_ros.nn.tcn import TCN, algorithm3
from palpation_ros.nn.training import TrainingCancelled

torch.set_num_threads(1)
PHANTOM = Path(__file__).resolve().parents[1] / "data" / "heart" / "phantom_heart.csv"  # shipped, data/heart/README.md
TINY = PredictorConfig(lstm_hidden=16, lstm_layers=2, lstm_max_epochs=2, tcn_channels=8, tcn_max_epochs=2,
                       train_samples=200)


@pytest.fixture(scope="module")
def series():
    return data.realistic(duration_s=12.0, seed=3)


def stream_all(model, x):
    s = model.stream()
    return [s.push(row) for row in x]


@pytest.mark.parametrize("kind,multistep", [("ar", "recursive"), ("var", "direct"), ("var", "recursive"),
                                            ("tcn", "direct"), ("tcn", "recursive"), ("lstm", "direct"),
                                            ("lstm", "recursive")])
def test_streaming_equals_full_window_inference(series, kind, multistep):
    x = series.features(kind != "ar")[:260]
    cfg = TINY.replace(**({} if kind == "ar" else {f"{kind}_multistep": multistep}))
    model = training.train(kind, x[:200], cfg, max_horizon=5, seed=1)
    streamed = stream_all(model, x)
    batch = model.predict_series(x)
    w = model.window
    assert all(p is None for p in streamed[: w - 1])
    for t in (w - 1, w + 7, 150, 259):
        window = model.predict_window(x[: t + 1])  # the window (LSTM: the whole history from a reset state)
        np.testing.assert_allclose(streamed[t], window, atol=1e-4, rtol=1e-5)
        np.testing.assert_allclose(batch[t], window, atol=1e-4, rtol=1e-5)


def test_tcn_receptive_field_fits_the_window():
    cfg = PredictorConfig()
    assert cfg.tcn_receptive_field == 31 <= cfg.window_steps
    assert networks.NetForecaster("tcn", 12, 5, cfg).net.receptive_field == cfg.tcn_receptive_field
    with pytest.raises(ValueError, match="receptive field"):
        PredictorConfig(window_steps=20)


def test_the_shared_stream_equals_the_full_sequence_in_algorithm_3s_block_shape():
    """Algorithm 3: 1 × 1 input projection, one convolution per block and the plain sum, 1 × 1 output;
    in float64 the only difference is rounding, from the first sample (zero padding) on."""
    torch.manual_seed(0)
    tcn = TCN(12, 8, algorithm3(3, (1, 2, 4, 8), dropout=0.05), outputs=15).double().eval()
    x = torch.randn(1, 80, 12, dtype=torch.float64)
    with torch.no_grad():
        full = tcn(x)[0].numpy()
    stream = TCNStream(tcn)
    steps = [stream.step(row) for row in x[0].numpy()]
    np.testing.assert_allclose(np.concatenate(steps), full, rtol=0, atol=1e-12)
    before = stream.copy()
    stream.copy().step(x[0, 0].numpy())  # the recursive rollout looks ahead on a copy
    assert stream.count == 80
    np.testing.assert_array_equal(stream.step(x[0, 1].numpy()), before.step(x[0, 1].numpy()))


def test_heart_training_runs_the_shared_loop_and_reports_the_best_epoch(series):
    x = series.features(True)[:200]
    for kind in ("tcn", "lstm"):
        losses = []
        model = training.train(kind, x, TINY.replace(tcn_max_epochs=4, lstm_max_epochs=3), max_horizon=3, seed=1,
                             progress=lambda epoch, loss: losses.append(loss))
        assert model.epochs_run == len(losses) and model.best_val_loss == pytest.approx(min(losses), rel=1e-9)
        assert not model.net.training


def test_a_seed_is_one_network_whatever_ran_before(series):
    """The initial weights come from the seed too, not from what the process drew before."""
    x = series.features(True)[:200]
    first = training.train("tcn", x, TINY, max_horizon=3, seed=4).predict_series(x)
    torch.rand(7)
    np.testing.assert_array_equal(training.train("tcn", x, TINY, max_horizon=3, seed=4).predict_series(x), first)


def test_ar_recovers_known_coefficients():
    rng = np.random.default_rng(0)
    a = np.array([1.5, -0.75, 0.1])  # a stable AR(3)
    s = np.zeros(5000)
    for t in range(3, len(s)):
        s[t] = a @ s[t - 3: t][::-1] + rng.normal(0, 0.1)
    x = np.stack([s, 0.5 * s, -s], axis=1) + np.array([1.0, 2.0, 3.0])
    model = linear.ARForecaster(3, 2, order=3).fit(x)
    for axis in range(3):
        np.testing.assert_allclose(model.coef[axis], a, atol=0.03)
    # Recursive multi-step (Algorithm 1, step 5): the 2-step prediction feeds the 1-step one back.
    last = x[-3:, 0] - model.mean[0]
    one = model.coef[0] @ last[::-1]
    two = model.coef[0] @ np.r_[one, last[::-1][:2]]
    np.testing.assert_allclose(model.predict_series(x[-3:])[-1, :, 0] - model.mean[0], [one, two], atol=1e-9)


def test_horizon_formula_on_the_seeds_numbers():
    # §4.4.1: vision 18–20 ms, inference 1.1 ms, IK 3.3 ms, actuation 132–140 ms, 25 Hz.
    budget = LatencyBudget(sensing_s=0.019, inference_s=0.0011, ik_s=0.0033, actuation_s=0.136)
    assert budget.horizon_steps(0.04) == 4
    for sensing, actuation in ((0.018, 0.132), (0.020, 0.140)):
        assert LatencyBudget(sensing, 0.0011, 0.0033, actuation).horizon_steps(0.04) == 4
    assert horizon_steps(0.1, 0.04) == 3  # 2.5 rounds up, not to even
    preds = np.array([[1.0, 0, 0], [2.0, 0, 0], [4.0, 0, 0]])
    np.testing.assert_allclose(interpolate_horizon(np.zeros(3), preds, 2.25), [2.5, 0, 0])
    np.testing.assert_allclose(interpolate_horizon(np.zeros(3), preds, 0.5), [0.5, 0, 0])
    with pytest.raises(ValueError, match="outside"):
        interpolate_horizon(np.zeros(3), preds, 3.5)


def write(tmp_path, text, name="h.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("text,message", [
    ("t,x,y\n0,1,2\n", "missing column(s) z"),
    ("t,x,y,z,foo\n0,1,2,3,4\n", "unexpected column(s) foo"),
    ("t,x,y,z,aux1_x,aux1_y\n0,1,2,3,4,5\n", "auxiliary point 1 lacks column(s) aux1_z"),
    ("t,x,y,z\n0,1,2,3\n0.04,1,nan,3\n", "NaN/Inf POI value in sample 1"),
    ("t,x,y,z\n0,1,2,3\n0.04,1,2,3\n0.03,1,2,3\n", "not strictly increasing"),
    ("t,x,y,z\n0,1,2,3\n0.04,1,2,3\n0.2,1,2,3\n", "not uniform"),
    ("t,x,y,z\n", "too short"),
    ("t,x,y,z\n0,1,2,abc\n", "h.csv:2: not a number"),
    ("t,x,y,z\n\n0,1,2,3\n0.04,1,\"2\"3,3\n", "h.csv:4: cannot parse CSV"),
])
def test_bad_inputs_are_clear_errors(tmp_path, text, message):
    with pytest.raises(ValueError) as err:
        data.read_csv(write(tmp_path, text))
    assert message in str(err.value)


def test_too_short_series_for_training_is_a_clear_error(series):
    with pytest.raises(ValueError, match="too short"):
        training.train("tcn", series.features(True)[:40], TINY, max_horizon=5)
    with pytest.raises(ValueError, match="too short"):
        training.train("var", series.features(True)[:40], TINY, max_horizon=5)
    with pytest.raises(FileNotFoundError):
        data.read_csv("/nonexistent/heart.csv")


def test_csv_round_trip_and_phantom_file(tmp_path, series):
    path = tmp_path / "r.csv"
    data.write_csv(series, path)
    back = data.read_csv(path)
    assert back.n_aux == 3 and back.n == series.n
    np.testing.assert_allclose(back.poi_mm, series.poi_mm, atol=1e-6)
    phantom = data.read_csv(PHANTOM)
    assert phantom.n == 750 and phantom.n_aux == 3 and abs(phantom.dt_s - 0.04) < 1e-9


def test_generators_are_seeded():
    a, b, c = data.realistic(seed=1), data.realistic(seed=1), data.realistic(seed=2)
    np.testing.assert_array_equal(a.poi_mm, b.poi_mm)
    assert not np.allclose(a.poi_mm, c.poi_mm)
    s = data.synthetic_seed()
    assert s.n == 750 and abs(s.poi_mm).max() <= 2.0 + 1e-9


def test_mcap_bag_reader(tmp_path, series):
    from geometry_msgs.msg import PointStamped
    from rclpy.serialization import serialize_message

    from palpation_ros.bags.writer import BagWriter

    bag = tmp_path / "bag"
    writer = BagWriter(bag)
    writer.add_topic("/heart/poi", "geometry_msgs/msg/PointStamped")
    writer.add_topic("/heart/ap1", "geometry_msgs/msg/PointStamped")
    for k in range(60):
        stamp_ns = int(round(series.t_s[k] * 1e9)) + 1_000_000_000
        for topic, xyz in (("/heart/poi", series.poi_mm[k]), ("/heart/ap1", series.aux_mm[k, :3])):
            msg = PointStamped()
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
            msg.header.frame_id = "camera"
            msg.point.x, msg.point.y, msg.point.z = (float(v) for v in xyz)
            writer.write(topic, serialize_message(msg), stamp_ns)
    writer.close()
    back = data.load(bag, "/heart/poi", ("/heart/ap1",))
    assert back.n == 60 and back.n_aux == 1
    np.testing.assert_allclose(back.poi_mm, series.poi_mm[:60])
    np.testing.assert_allclose(back.aux_mm, series.aux_mm[:60, :3])
    with pytest.raises(ValueError, match="no topic /nope"):
        data.load(bag, "/nope")


def test_stream_gaps_are_detected_filled_and_reported(series):
    x = series.features(True)
    model = training.train("var", x[:200], TINY.replace(var_multistep="direct"), max_horizon=5)
    dt = series.dt_s
    sp = StreamingPredictor(model, dt, horizon_steps=3.9, max_gap_fill_steps=3)
    sample = lambda k: Sample(series.t_s[k], x[k, :3], x[k, 3:])  # noqa: E731
    preds = [sp.update(sample(k)) for k in range(100)]
    assert preds[-1].status == "ok" and preds[-1].valid
    assert abs(preds[-1].target_t_s - (series.t_s[99] + 3.9 * dt)) < 1e-9
    # One missing sample: filled by interpolation, reported, the prediction stays valid.
    gap = sp.update(sample(101))
    assert gap.status == "gap_filled" and gap.missing_samples == 1 and gap.valid
    # The filled state matches a stream that saw the interpolated sample.
    ref = model.stream()
    for k in range(100):
        ref.push(x[k])
    ref.push(0.5 * (x[99] + x[101]))
    np.testing.assert_allclose(gap.steps_mm, ref.push(x[101]), atol=1e-9)
    # A long jump resets the model: it warms up again and says so.
    jump = sp.update(sample(150))
    assert jump.status == "reset_after_gap" and jump.missing_samples == 48 and not jump.valid
    # NaN and out-of-order samples are dropped and counted.
    assert sp.update(Sample(series.t_s[151], np.array([np.nan, 0, 0]), x[151, 3:])).status == "dropped_nan"
    assert sp.update(sample(140)).status == "dropped_out_of_order"
    assert sp.stats["gaps"] == 2 and sp.stats["resets"] == 1 and sp.stats["filled_samples"] == 1
    assert sp.stats["dropped_nan"] == 1 and sp.stats["dropped_out_of_order"] == 1
    with pytest.raises(ValueError, match="auxiliary"):
        sp.update(Sample(series.t_s[152], x[152, :3]))


def test_training_can_be_stopped_from_another_thread(series):
    import threading

    stop = threading.Event()
    stop.set()
    with pytest.raises(TrainingCancelled):
        training.train("tcn", series.features(True)[:200], TINY, max_horizon=3, stop=stop)


def test_params_file_loads():
    predictor, track, source = load_configs()
    assert predictor.choose_settings and predictor.window_steps_min < predictor.window_steps_max
    assert predictor.lstm_hidden == 600 and predictor.tcn_dilations == (1, 2, 4, 8)
    assert track.track_actuation_delay_s == pytest.approx(0.136)
    assert source["rate_hz"] == 25.0


def test_cli_eval_json(tmp_path):
    path = tmp_path / "r.csv"
    data.write_csv(data.realistic(duration_s=28.0, seed=5), path)
    result = subprocess.run([sys.executable, "-m", "palpation_ros.cli.main", "heart", "eval", "--data", str(path),
                             "--models", "ar", "--horizons", "1,4", "--repeats", "2", "--json"],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert {(r["model"], r["horizon"]) for r in report["results"]} == {("ar", 1), ("ar", 4)}
    for r in report["results"]:
        assert set(r) >= {"model", "horizon", "rmse_mm_mean", "rmse_mm_sd", "rmse_per_axis_mm_mean"}
        assert 0 < r["rmse_per_axis_mm_mean"] < r["rmse_mm_mean"]
    assert [h["horizon"] for h in report["hold_last"]] == [1, 4] and report["hold_last"][0]["rmse_mm"] > 0
    for h in report["hold_last"]:
        assert h["rmse_per_axis_mm"] == pytest.approx(np.mean(h["rmse_axis_mm"]))
    assert report["settings"]["ar"]["window_steps"] >= 16 and report["settings"]["ar"]["reasons"]
    bad = subprocess.run([sys.executable, "-m", "palpation_ros.cli.main", "heart", "eval", "--data", str(path),
                          "--models", "nope"], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "unknown model 'nope'" in bad.stderr
    text = subprocess.run([sys.executable, "-m", "palpation_ros.cli.main", "heart", "eval", "--data", str(path),
                           "--models", "var", "--horizons", "4", "--repeats", "1"],
                          capture_output=True, text=True, timeout=120)
    assert text.returncode == 0, text.stderr
    assert "hold last" in text.stdout and "floor: the beat" in text.stdout
    assert "per-axis" in text.stdout and "settings from the training part" in text.stdout and "var order" in text.stdout


def test_cli_compensate_tracks_with_prediction_far_better_than_without(capsys):
    result = subprocess.run([sys.executable, "-m", "palpation_ros.cli.main", "heart", "compensate", "--data",
                             "realistic:3", "--models", "ar,var", "--json"],
                            capture_output=True, text=True, timeout=180)
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    tracking = report["tracking_rmse_mm"]
    assert set(tracking) == {"none", "ar", "var"}
    assert tracking["var"] <= 0.4 * tracking["none"], tracking   # the closed-loop figure
    from palpation_ros.cli.heart import _print_compensate

    _print_compensate("realistic generator (seed 3)", report)  # what the command prints without --json
    text = capsys.readouterr().out
    assert "best: var" in text and "% of no prediction" in text


def test_spatial_reference_recovers_a_linear_point_and_explains_the_st_lstm_figure():
    from palpation_ros.heart.spatial import spatial_reference

    rng = np.random.default_rng(0)
    t = np.arange(400) / 25.0
    poi = np.c_[np.sin(2 * np.pi * 1.2 * t), np.cos(2 * np.pi * 0.3 * t), np.sin(2 * np.pi * 2.1 * t)]
    aux1, aux2 = poi @ rng.normal(size=(3, 3)), np.c_[np.cos(2 * np.pi * 1.2 * t), t % 1.0, np.sin(5 * t)]
    noise_mm = 0.01
    aux3 = 0.5 * aux1 - 0.2 * aux2 + 3.0 + rng.normal(0.0, noise_mm, (400, 3))  # a linear map of the others
    series = data.HeartSeries(t, poi, np.hstack([aux1, aux2, aux3]), "linear")
    reference = {r["point"]: r["rmse_mm"] for r in spatial_reference(series, 300, np.arange(300, 400))}
    assert set(reference) == {"poi", "aux1", "aux2", "aux3"}
    assert reference["aux3"] == pytest.approx(np.sqrt(3) * noise_mm, rel=0.25)
    assert spatial_reference(data.HeartSeries(t, poi, np.zeros((400, 0)), "poi only"), 300, np.arange(300, 400)) == []
    # On the phantom data: AP3 from the others is the paper's 0.06–0.09 mm, the POI is not.
    phantom = {r["point"]: r["rmse_mm"] for r in spatial_reference(data.read_csv(PHANTOM), 600, np.arange(600, 750))}
    assert phantom["aux3"] < 0.09 < phantom["poi"]


def test_the_predictability_floor_is_the_noise_left_by_a_repeating_beat_and_not_below_it():
    from palpation_ros.heart.floor import predictability_floor

    rng = np.random.default_rng(4)
    t = np.arange(750) / 25.0
    f0_hz, noise_mm = 1.37, 0.1
    beat = np.stack([np.sin(2 * np.pi * f0_hz * t + a) + 0.3 * np.sin(4 * np.pi * f0_hz * t) for a in (0, 1, 2)], 1)
    aux = np.hstack([beat * g + rng.normal(0.0, noise_mm, beat.shape) for g in (0.8, 1.2)])
    test = np.arange(600, 750)
    noisy = data.HeartSeries(t, beat + rng.normal(0.0, noise_mm, beat.shape), aux, "beat + white noise")
    floor = predictability_floor(noisy, 600, test, [1, 4])
    assert floor["fundamental_hz"] == pytest.approx(f0_hz, abs=1e-3)
    assert floor["periodic_rmse_mm"] == pytest.approx(np.sqrt(3) * noise_mm, rel=0.15)
    assert all(r["rmse_mm"] > 0.97 * floor["periodic_rmse_mm"] for r in floor["residual_forecast"])
    assert floor["remaining_lag_correlations_outside_95_band"] < 0.3
    # The seed's signal adds respiration to the beat: the past predicts what a single beat leaves.
    seed = data.synthetic_seed()
    seed_floor = predictability_floor(seed, 600, np.arange(600, seed.n), [4])
    assert seed_floor["residual_forecast"][0]["rmse_mm"] < 0.1 * seed_floor["periodic_rmse_mm"]
    # On the phantom data a forecast cannot go below ≈ 0.18 mm.
    phantom = predictability_floor(data.read_csv(PHANTOM), 600, np.arange(600, 750), [4])
    assert 0.15 < phantom["periodic_rmse_mm"] < phantom["residual_forecast"][0]["rmse_mm"] + 0.005


def test_the_hold_model_predicts_the_newest_sample_at_every_horizon():
    from palpation_ros.heart.config import PredictorConfig
    from palpation_ros.heart.training import train

    x = np.arange(60.0).reshape(10, 6)  # POI and one auxiliary point
    model = train("hold", x, PredictorConfig(model="hold"), max_horizon=4)
    np.testing.assert_array_equal(model.predict_series(x)[:, 2], x[:, :3])
    stream = model.stream()
    np.testing.assert_array_equal(stream.push(x[3]), np.repeat(x[3:4, :3], 4, axis=0))


def test_both_metrics_on_a_known_error():
    from palpation_ros.heart.metrics import per_axis_rmse, rmse

    error = np.array([[3.0, 4.0, 0.0]] * 10)  # 5 mm off every time
    assert rmse(error)[0] == pytest.approx(5.0) and per_axis_rmse(error) == pytest.approx(7.0 / 3.0)
    error = np.array([[1.0, 0.0, 0.0], [0.0, 2.0, 0.0]])
    assert rmse(error)[0] == pytest.approx(np.sqrt(2.5))
    assert per_axis_rmse(error) == pytest.approx((np.sqrt(0.5) + np.sqrt(2.0) + 0.0) / 3)
    isotropic = np.random.default_rng(0).normal(0.0, 0.1, (20000, 3))  # equal spread: per-axis = 3D / √3
    assert per_axis_rmse(isotropic) == pytest.approx(rmse(isotropic)[0] / np.sqrt(3), rel=0.01)


def two_components(beat_s: float, breath_s: float, seconds: float = 24.0, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * 25)) / 25.0
    beat = np.sin(2 * np.pi * t / beat_s)[:, None] * [0.3, -0.2, 1.0] + 0.4 * np.sin(4 * np.pi * t / beat_s)[:, None]
    breath = np.sin(2 * np.pi * t / breath_s)[:, None] * [1.0, 0.5, 0.0]
    return 50.0 + beat + breath + rng.normal(0.0, 0.05, (len(t), 3))


def test_settings_follow_the_data():
    from palpation_ros.heart.settings import choose, components

    cfg = PredictorConfig()
    found = components(two_components(0.8, 4.0), 0.04, cfg.component_share_min)
    periods = sorted(c.period_s for c in found)
    assert periods[-1] == pytest.approx(4.0, rel=0.05) and any(abs(p - 0.8) < 0.02 for p in periods)
    short = choose("lstm", two_components(0.8, 3.0), 0.04, cfg)
    long = choose("lstm", two_components(0.8, 5.0), 0.04, cfg)
    # The window covers the slowest component's period (to within the spectrum's resolution) …
    assert short.cfg.window_steps == pytest.approx(3.0 / 0.04, rel=0.05)
    assert long.cfg.window_steps == pytest.approx(5.0 / 0.04, rel=0.05)
    # … and the TCN's receptive field covers the window: a beat alone needs fewer levels than with breathing.
    beat_only = choose("tcn", two_components(0.8, 1e9), 0.04, cfg)
    with_breathing = choose("tcn", two_components(0.8, 3.0), 0.04, cfg)
    assert beat_only.cfg.window_steps >= beat_only.cfg.tcn_receptive_field >= 0.8 / 0.04
    assert with_breathing.cfg.window_steps >= with_breathing.cfg.tcn_receptive_field >= 3.0 / 0.04
    assert len(beat_only.cfg.tcn_dilations) < len(with_breathing.cfg.tcn_dilations)
    # A longer beat gets a longer AR order too: the order is picked among multiples of the periods.
    fast = choose("ar", two_components(0.6, 1e9, seed=1), 0.04, cfg)
    slow = choose("ar", two_components(1.0, 1e9, seed=1), 0.04, cfg)
    assert slow.cfg.ar_order > fast.cfg.ar_order
    assert set(fast.validation_mm["ar"]) >= {int(round(0.6 / 0.04))}
    assert any("ar order" in r for r in slow.reasons)
    # Off: the params file's values stand.
    assert choose("var", two_components(0.8, 3.0), 0.04, cfg.replace(choose_settings=False)).cfg == cfg.replace(
        choose_settings=False)


def test_the_generator_breathes_at_its_own_period_and_along_its_own_direction():
    from palpation_ros.heart.settings import components

    for period_s in (3.5, 5.5):
        # (its rate wanders by 10 %, so a minute's mean period is the nominal one to within ≈ 10 %)
        series = data.realistic(duration_s=60.0, seed=8, breathing_period_s=period_s)
        found = components(series.poi_mm, series.dt_s, 0.05)
        slowest = max(found, key=lambda c: c.period_s)
        assert slowest.period_s == pytest.approx(period_s, rel=0.1) and slowest.power_share > 0.15
        assert any(0.6 < c.period_s < 1.0 for c in found)  # and the beat (60–90 per minute)
        # Its direction differs from the beat's: principal axes of the two bands.
        spectrum = np.fft.rfft(series.poi_mm - series.poi_mm.mean(axis=0), axis=0)
        freqs = np.fft.rfftfreq(series.n, series.dt_s)

        def axis(low, high):
            band = np.fft.irfft(np.where(((freqs >= low) & (freqs < high))[:, None], spectrum, 0), series.n, axis=0)
            return np.linalg.svd(band, full_matrices=False)[2][0]

        assert abs(axis(0.1, 0.45) @ axis(0.9, 1.6)) < np.cos(np.radians(45))
    default = data.realistic(duration_s=60.0, seed=8)
    assert 2.7 <= max(c.period_s for c in components(default.poi_mm, default.dt_s, 0.05)) <= 6.6


def test_the_dual_fourier_series_streams_as_it_predicts_and_models_both_components():
    from palpation_ros.heart.settings import choose

    x = two_components(0.8, 4.0, seconds=30.0)
    cfg = PredictorConfig()
    settings = choose("fourier", x[:600], 0.04, cfg)
    assert settings.cfg.fourier_beat_cycles_per_step == pytest.approx(0.04 / 0.8, rel=0.03)
    assert settings.cfg.fourier_breathing_cycles_per_step == pytest.approx(0.04 / 4.0, rel=0.05)
    model = training.train("fourier", x[:600], settings.cfg, max_horizon=5)
    assert len(model.harmonics) == 2
    batch = model.predict_series(x)
    streamed = stream_all(model, x)
    assert all(p is None for p in streamed[: model.window - 1])
    for t in (model.window - 1, 640, 749):
        np.testing.assert_allclose(streamed[t], batch[t], atol=1e-9)
        np.testing.assert_allclose(model.predict_window(x[: t + 1]), batch[t], atol=1e-9)
    # Two strictly periodic components and 0.05 mm noise: 4 steps ahead it is near the noise.
    error = batch[np.arange(600, 746), 3] - x[np.arange(604, 750), :3]
    assert np.sqrt((error ** 2).sum(axis=1).mean()) < 0.15
    with pytest.raises(ValueError, match="no beat"):
        training.train("fourier", x[:600], cfg, max_horizon=5)
