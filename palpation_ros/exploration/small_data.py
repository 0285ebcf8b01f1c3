"""The small-data protocol of ``palpation explore`` and the uncertainty of a held-out accuracy.

With a 60/40 split of 16 palpations per action, 4 of them over a nodule, each action is fitted on
2 nodule palpations and scored on 7, and its accuracy moves in steps of 1/7. The small-data protocol
keeps the same outer split (the held-out palpations still judge the pick) and:

- **variance prior** (``variance_prior``, ``framework.VariancePrior``): every model shrinks its class
  variances towards the action's pooled within-class variance (``prior_strength`` pseudo-palpations),
  so a class of two palpations does not take the gap between them as its spread, and that pooled
  variance towards the actions' mean (``shared_prior_strength`` degrees of freedom), so an action whose
  few palpations happen to lie close does not take that as its spread (docs/exploration.md: with it
  the known-best action is picked in 640 of 640 splits over 32 sets, against 582 without);
- **ranking**: the actions are ranked by B^u of that training fit (Eq. 3, uniform priors). B^u by
  cross-validation was the ranking before, and picked worse: with 2 nodule palpations a fold's nodule
  class is one palpation, scored on the other, so the estimate's spread from split to split swamps the
  optimism it removes, and among 16 weak actions one always scores high by chance. The in-sample B^u
  is optimistic for every action alike (each has the same palpations a class), which a ranking does
  not see (docs/exploration.md: before the shared prior, the known-best action was picked in 140 of
  160 splits over 8 sets against 128, the majority beaten in 151 against 137);
- **cross-validated figures**, reported beside the ranking (``cross_validated``): folds by
  scikit-learn, leave-one-out when the rarest class has fewer training palpations than ``cv_folds``,
  else ``cv_repeats`` × stratified ``cv_folds``-fold, every model the framework's ``ActionModel``
  fitted on the fold's training part. Each out-of-fold projection is put on a common scale,
  z = ±(w − mid) / sd (mid = the mean of the fold model's class means, sd = the root mean of its class
  variances, the sign such that the last class lies above the first, so that folds with PCA's sign
  flipped agree); a palpation held out in several repeats takes its mean z; the classes' Gaussians
  over z (with the same prior) give Ψ, B^u and ζ (Eq. 4); the accuracy is balanced;
- **class-balanced scoring**: uniform class priors in B^u and in the classification (Eq. 6), and the
  cross-validated accuracy is balanced (the mean of the per-class recalls), so that a 1:3 set cannot
  score 0.75 by calling everything the majority class.

The protocol is chosen by itself (``choose_protocol``) when the rarest class of some action has fewer
than ``small_below`` training palpations; the project's own experiment (12 a class and action) keeps
the 60/40 protocol unchanged.
"""
from __future__ import annotations

import dataclasses

import numpy as np
from scipy import stats
from sklearn.model_selection import LeaveOneOut, RepeatedStratifiedKFold

from palpation_ros.exploration import framework as fw

PROTOCOLS = ("auto", "split", "small")


@dataclasses.dataclass(frozen=True)
class SmallDataConfig:
    small_below: int = 5           # auto: small protocol when an action has fewer training palpations of a class
    prior_strength: float = 4.0    # κ, pseudo-palpations of the variance prior
    cv_folds: int = 5
    cv_repeats: int = 10
    shared_prior_strength: float = 16.0   # κ₀, degrees of freedom of the prior shared by the actions

    def __post_init__(self):
        if self.cv_folds < 2 or self.cv_repeats < 1 or self.small_below < 0 or self.prior_strength < 0 \
                or self.shared_prior_strength < 0:
            raise ValueError(f"SmallDataConfig: need cv_folds >= 2, cv_repeats >= 1, small_below >= 0, "
                             f"prior_strength >= 0 and shared_prior_strength >= 0, got {self}")


def choose_protocol(requested: str, fewest_train_per_class: int, config: SmallDataConfig) -> str:
    """'split' or 'small'. ``fewest_train_per_class``: the fewest training palpations of one class in
    one action. The small protocol needs 2 (one to fit, one to hold out); with fewer, 'small' is an error
    and 'auto' falls back on the split."""
    if requested not in PROTOCOLS:
        raise ValueError(f"--protocol: expected one of {', '.join(PROTOCOLS)}, got {requested!r}")
    if requested == "small" and fewest_train_per_class < 2:
        raise ValueError(f"--protocol small: an action has {fewest_train_per_class} training palpation(s) of a "
                         "class; cross-validation needs at least 2 (raise --train-fraction)")
    if requested != "auto":
        return requested
    return "small" if 2 <= fewest_train_per_class < config.small_below else "split"


def variance_prior(actions, classes, noise_variance: float, config: SmallDataConfig) -> fw.VariancePrior:
    """The small protocol's prior on class variances: ``actions`` gives each action's training (X, labels).

    The shared variance s²₀ is the mean over the actions of their pooled within-class variances, each
    on the action's own first principal component: the palpations are one skin's on one phantom, in
    one unit (counts or N), so their spreads are alike a priori, and an action's few degrees of freedom
    (7 in issue 15's set) cannot tell a quiet action from a lucky one. That is the failure this prior
    mends: a light press whose two training nodule palpations happen to lie together, clear of its
    inclusion-free ones, looked better separated than the deep press, whose press depth varies more
    (docs/exploration.md)."""
    pooled = [fw.ActionModel.fit(X, labels, classes, noise_variance).pooled_variance for X, labels in actions]
    return fw.VariancePrior(config.prior_strength, float(np.mean(pooled)), config.shared_prior_strength)


def cross_validated(X, labels, classes, noise_variance: float, config: SmallDataConfig, seed: int = 0,
                    prior: fw.VariancePrior | None = None) -> dict:
    """One action's benefit, confidence and balanced accuracy, estimated within its training palpations.

    X: (n, D) flattened images, labels: (n,) class names, every class at least twice; prior: the fold
    models' variance prior (default: κ of ``config`` alone)."""
    X, labels = np.asarray(X, float).reshape(len(X), -1), np.asarray(labels)
    prior = prior or fw.VariancePrior(config.prior_strength)
    fewest = min(int(np.sum(labels == c)) for c in classes)
    if fewest < 2:
        raise ValueError("cross_validated: every class needs at least 2 training palpations")
    if fewest < config.cv_folds:
        folds, scheme = LeaveOneOut(), "leave-one-out"
    else:
        folds = RepeatedStratifiedKFold(n_splits=config.cv_folds, n_repeats=config.cv_repeats, random_state=seed)
        scheme = f"{config.cv_repeats} x stratified {config.cv_folds}-fold"
    z_sum, hits, held = np.zeros(len(X)), np.zeros(len(X)), np.zeros(len(X))
    expected = np.zeros(len(classes))   # the fold models' class means on the z scale, summed
    for train, test in folds.split(X, labels):
        model = fw.ActionModel.fit(X[train], labels[train], classes, noise_variance, prior)
        sign = 1.0 if model.means[-1] >= model.means[0] else -1.0
        mid, sd = model.means.mean(), np.sqrt(model.variances.mean())
        z_sum[test] += sign * (model.project(X[test]) - mid) / sd
        expected += sign * (model.means - mid) / sd
        hits[test] += model.predict(X[test]) == labels[test]
        held[test] += 1
    z, correct = z_sum / held, hits / held
    groups = [z[labels == c] for c in classes]
    squares = np.array([np.sum((g - g.mean()) ** 2) for g in groups])
    dof = np.array([len(g) - 1 for g in groups], float)
    variances = np.maximum(fw.class_variances(squares, dof, fw.VariancePrior(config.prior_strength)),
                           fw.ABSOLUTE_FLOOR)
    benefit = fw.unbiased_benefit(_directed_psi(np.array([g.mean() for g in groups]), variances, expected))
    recalls = [float(correct[labels == c].mean()) for c in classes]
    return {"benefit": benefit, "confidence": float(fw.confidence(benefit)),
            "balanced_accuracy": float(np.mean(recalls)), "scheme": scheme}


def _directed_psi(means, variances, expected) -> np.ndarray:
    """Ψ of the out-of-fold class Gaussians, counting a separation only in the direction the fold models
    expect (``expected``: their class means on the same scale): held-out palpations that fall on the
    wrong side of the other class, as leave-one-out's do on an action that separates nothing (a class
    mean refitted without the held-out palpation moves away from it), overlap completely (Ψ = the
    coefficient of equal means) instead of reading as a separation."""
    order = np.sign(expected[None, :] - expected[:, None])
    gap = np.maximum(order * (means[None, :] - means[:, None]), 0.0)
    return fw.bhattacharyya_coefficient(gap, variances[:, None], 0.0, variances[None, :])


def balanced_accuracy(true_labels, predicted, classes) -> float:
    """The mean over classes of the share of each class's palpations classified as it (classes absent
    from ``true_labels`` are skipped)."""
    true_labels, predicted = np.asarray(true_labels), np.asarray(predicted)
    recalls = [np.mean(predicted[true_labels == c] == c) for c in classes if np.any(true_labels == c)]
    return float(np.mean(recalls))


def wilson_interval(correct: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """The Wilson score interval of a proportion correct / n (scipy's binomtest)."""
    if n < 1 or not 0 <= correct <= n:
        raise ValueError(f"wilson_interval: need 0 <= correct <= n and n >= 1, got {correct} of {n}")
    ci = stats.binomtest(int(correct), int(n)).proportion_ci(confidence_level=level, method="wilson")
    return float(ci.low), float(ci.high)


def held_out_report(true_labels, predicted, train_labels, classes) -> dict:
    """The picked action's held-out score: accuracy with its 95 % Wilson interval, the balanced accuracy,
    and the majority baseline (the training palpations' most frequent class, called for every held-out
    palpation)."""
    true_labels, predicted = np.asarray(true_labels), np.asarray(predicted)
    correct, n = int(np.sum(true_labels == predicted)), len(true_labels)
    names, counts = np.unique(np.asarray(train_labels), return_counts=True)
    majority = names[int(np.argmax(counts))]
    majority_accuracy = float(np.mean(true_labels == majority))
    low, high = wilson_interval(correct, n)
    return {"accuracy": correct / n, "correct": correct, "held_out": n, "wilson_95": [low, high],
            "balanced_accuracy": balanced_accuracy(true_labels, predicted, classes),
            "majority_class": str(majority), "majority_accuracy": majority_accuracy,
            "beats_majority": bool(correct / n > majority_accuracy)}
