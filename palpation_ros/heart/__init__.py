"""Beating-heart motion prediction for latency compensation (seed 001, issue 5), with no rclpy import.

- ``data``: CSV / MCAP readers, the seed's synthetic signal, a realistic generator;
- ``forecaster``: the interface every forecaster shares (series, window and streaming inference);
- ``linear`` (hold, AR, VAR on POI + APs), ``fourier``, ``networks`` (LSTM, TCN): the forecasters;
- ``training``: ``train()``, the one entry point that fits any of them;
- ``streaming``: ``StreamingPredictor.update(sample) -> Prediction`` with gap handling;
- ``latency``: the horizon from the latency budget, fractional horizons;
- ``evaluate``: the seed's offline protocol; ``compensate``: the closed loop on the simulated follower;
- ``bench``: ``bench_heart()`` (the tracking law is ``palpation_ros/control/cartesian.py``).
"""
