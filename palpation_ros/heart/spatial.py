"""The ST-LSTM reference figure, explained: a point estimated from the *other* points at the same instant.

The ST-LSTM paper's 0.06–0.09 mm on the phantom-heart data comes from its released code
(zwr-04/ST-LSTM, ``cyclePredictWithRNN.m``): the spatio-temporal model predicts the last point of the
stack (AP3) while the true positions of the POI, AP1 and AP2 *at the predicted time* are fed in at
every step. That is a spatial estimate with no horizon, not a forecast: in latency compensation the
other points' future positions are no more known than the POI's. This module computes that
reference by ordinary least squares (train on the first samples, score on the rest), so the
offline protocol can show it next to the H-step forecasts:

    p̂_k(t) = W_k [p_j(t) for j ≠ k ; 1]
"""
from __future__ import annotations

import numpy as np

from palpation_ros.heart.data import HeartSeries
from palpation_ros.heart.metrics import rmse


def point_names(series: HeartSeries) -> list[str]:
    return ["poi"] + [f"aux{i + 1}" for i in range(series.n_aux)]


def spatial_reference(series: HeartSeries, n_train: int, test: np.ndarray) -> list[dict]:
    """3D RMSE (mm) on the ``test`` samples of each point estimated linearly from the others at the
    same instant, fitted on the first ``n_train`` samples; empty without auxiliary points."""
    if series.n_aux == 0:
        return []
    points = np.hstack([series.poi_mm, series.aux_mm]).reshape(series.n, -1, 3)
    out = []
    for k, name in enumerate(point_names(series)):
        others = np.delete(points, k, axis=1).reshape(series.n, -1)
        design = np.c_[others, np.ones(series.n)]
        weights, *_ = np.linalg.lstsq(design[:n_train], points[:n_train, k], rcond=None)
        error = design[test] @ weights - points[test, k]
        out.append({"point": name, "rmse_mm": rmse(error)[0]})
    return out
