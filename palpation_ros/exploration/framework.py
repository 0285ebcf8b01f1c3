"""The Bayesian framework of seed 002 (Eq. 1–7): pure numpy/scipy/scikit-learn, no robot, no rclpy.

Data flow, for one action A_m:

1. a palpation gives a *temporal tactile image*: T time samples × K taxels (35 × 24 here, one channel,
   the normal force by default), flattened to a D = T·K row of ``X``;
2. PCA (scikit-learn, one component) fitted on the training rows of that action projects every row to a
   scalar w (``ActionModel``);
3. one Gaussian PDF p(w | C_k, A_m) per class (Eq. 1), mean and unbiased (n − 1) variance of the
   class's projections (the population variance of a few palpations underestimates their spread:
   by half with two), with a **variance floor**:

       σ²_k ← max(σ²_k, σ²_noise, VARIANCE_FLOOR_FRACTION · Var(w over every class of the action), ABSOLUTE_FLOOR)

   so a class with one sample, or with identical samples, gets a finite width instead of a zero
   variance (which would make the Bhattacharyya coefficient 0/0 and the likelihood infinite).
   σ²_noise is the sensor's white-noise variance per reading (``sensor_noise_variance``, estimated
   from the recordings themselves): PC1 is a unit vector, so that noise alone spreads w by σ²_noise,
   and no PDF can honestly be narrower. (After the initial pass, one palpation per class, every PDF
   sits at its floor and the between-palpation spread is unknown: B^u is then near 1 for every action
   and the search's second pass is in effect breadth first.) ``ABSOLUTE_FLOOR`` (1e-12) covers the
   case where every projection is identical;
4. Ψ_ks = Bhattacharyya coefficient of the class PDFs (Eq. 2, closed form for Gaussians);
5. unbiased benefit B^u_m = Σ_k P(C_k)² / Σ_s Ψ_ks P(C_s) (Eq. 3), in [max_k P(C_k)², 1]: 1 when
   every class is separated, Σ P² (1/K for uniform priors) when all overlap completely;
6. confidence ζ_m (Eq. 4, see ``confidence`` for the sign);
7. biased benefit B_m = 1 − (1 − B^u_m)^{1/n_m} (Eq. 5), n_m = palpation iterations done with A_m;
8. classification: argmax_k p(w | C_k, A_m) (Eq. 6); several palpations (or actions) of the same
   site combine by summing their log-likelihoods;
9. accuracy = correct / N_C (Eq. 7).

``bayesian_exploration`` and ``grid_search`` run the search of the seed's Fig. 6 over a pool of
training palpations per (class, action), scoring each iteration by the held-out accuracy of the
action that is top by B^u at that point.
"""
from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
from sklearn.decomposition import PCA

VARIANCE_FLOOR_FRACTION = 1e-3
ABSOLUTE_FLOOR = 1e-12


# -- Eq. 2: Bhattacharyya coefficient -------------------------------------------------------------------
def bhattacharyya_coefficient(mu1, var1, mu2, var2):
    """∫ √(p q) dx for p = N(mu1, var1), q = N(mu2, var2) (closed form; broadcasts; variances > 0)::

        BC = √(2 σ1 σ2 / (σ1² + σ2²)) · exp(−(μ1 − μ2)² / (4 (σ1² + σ2²)))
    """
    mu1, var1, mu2, var2 = (np.asarray(v, dtype=float) for v in (mu1, var1, mu2, var2))
    if np.any(var1 <= 0) or np.any(var2 <= 0):
        raise ValueError("bhattacharyya_coefficient: variances must be > 0 (apply the variance floor)")
    total = var1 + var2
    return np.sqrt(2.0 * np.sqrt(var1 * var2) / total) * np.exp(-((mu1 - mu2) ** 2) / (4.0 * total))


def confusion_matrix(means, variances) -> np.ndarray:
    """Ψ (K × K): Bhattacharyya coefficients between every pair of class PDFs (Ψ_kk = 1)."""
    m, v = np.asarray(means, float), np.asarray(variances, float)
    return bhattacharyya_coefficient(m[:, None], v[:, None], m[None, :], v[None, :])


# -- Eq. 3–5: benefits and confidence -----------------------------------------------------------------
def unbiased_benefit(psi, priors=None) -> float:
    """Eq. 3: B^u = Σ_k P(C_k)² / Σ_s Ψ_ks P(C_s); uniform priors by default."""
    psi = np.asarray(psi, float)
    k = psi.shape[0]
    priors = np.full(k, 1.0 / k) if priors is None else np.asarray(priors, float)
    return float(np.sum(priors ** 2 / (psi @ priors)))


def confidence(benefit):
    """Eq. 4, ζ = 1 − 1 / (2 + e^{B^u}).

    The seed prints ζ = 1 − 1/(2 + e^{−B^u}), which *falls* as B^u rises, whereas its text says ζ
    "increases monotonically when the discriminatory confusion reduces" and its Fig. 5b shows it rising
    with the training samples. The exponent's sign is taken as a typo: this form rises monotonically
    with B^u, from 2/3 at B^u = 0 to 0.788 at B^u = 1. ``confidence_as_printed`` is the literal form.
    """
    return 1.0 - 1.0 / (2.0 + np.exp(np.asarray(benefit, float)))


def confidence_as_printed(benefit):
    """The seed's Eq. 4 exactly as printed (decreasing in B^u); kept for reference only."""
    return 1.0 - 1.0 / (2.0 + np.exp(-np.asarray(benefit, float)))


def biased_benefit(benefit, n_performed):
    """Eq. 5: B = 1 − (1 − B^u)^{1/n}; n = iterations already done with the action (n ≥ 1)."""
    n = np.maximum(np.asarray(n_performed, float), 1.0)
    return 1.0 - np.clip(1.0 - np.asarray(benefit, float), 0.0, 1.0) ** (1.0 / n)


def sensor_noise_variance(X) -> float:
    """White-noise variance (per reading) of temporal tactile images X (N, T, K), T ≥ 3.

    A second difference along time, x[t+1] − 2 x[t] + x[t−1], of white noise has variance 6 σ², and of
    a palpation sampled as densely as ours (≥ 11 samples per second, motions ≤ 0.5 Hz) hardly anything
    else; the median over every (palpation, taxel) series keeps the few series a fast motion or the
    contact onset dominates from biasing it.
    """
    X = np.asarray(X, float)
    if X.ndim != 3 or X.shape[1] < 3:
        raise ValueError(f"sensor_noise_variance: X must be (N, T >= 3, K), got shape {X.shape}")
    second = X[:, 2:] - 2.0 * X[:, 1:-1] + X[:, :-2]
    return float(np.median(np.mean(second ** 2, axis=1)) / 6.0)


# -- Eq. 1, 6: per-action model --------------------------------------------------------------------------
def gaussian_logpdf(w, mean, var):
    w, mean, var = np.asarray(w, float), np.asarray(mean, float), np.asarray(var, float)
    return -0.5 * (np.log(2.0 * np.pi * var) + (w - mean) ** 2 / var)


@dataclasses.dataclass(frozen=True)
class VariancePrior:
    """The small-data protocol's prior on the class variances of an action's fit (none by default: the
    seed's fit). Two levels, each the mean of an inverse-gamma prior (a moderated variance, as limma
    moderates a gene's variance: Smyth 2004, Stat. Appl. Genet. Mol. Biol. 3, art. 3):

    - ``strength`` κ (pseudo-palpations): each class variance is shrunk towards the action's pooled
      within-class variance, so a class of two palpations borrows its width from the classes with many;
    - ``shared_strength`` κ₀ (degrees of freedom): that pooled variance is itself shrunk towards
      ``shared_variance`` s²₀ (the data's unit squared, on an action's first principal component),
      the within-class variance typical of every action, so an action whose few palpations happen to
      lie close together does not take that as its spread.
    """

    strength: float = 0.0
    shared_variance: float = 0.0
    shared_strength: float = 0.0

    def __post_init__(self):
        if min(self.strength, self.shared_variance, self.shared_strength) < 0:
            raise ValueError(f"VariancePrior: strengths and variance must be >= 0, got {self}")


def pooled_variance(squares: np.ndarray, dof: np.ndarray) -> float:
    """s²_p = Σ (n_k − 1) s²_k / Σ (n_k − 1) from each class's ``squares`` and ``dof`` (0 without dof)."""
    return float(squares.sum() / dof.sum()) if dof.sum() > 0 else 0.0


def class_variances(squares: np.ndarray, dof: np.ndarray, prior: VariancePrior = VariancePrior()) -> np.ndarray:
    """Each class's variance, not floored, from its (n_k − 1) s²_k (``squares``) and n_k − 1 (``dof``)
    under ``prior`` (ν = Σ (n_k − 1))::

        s̃²_p = (ν s²_p + κ₀ s²₀) / (ν + κ₀)
        σ²_k = ((n_k − 1) s²_k + κ s̃²_p) / (n_k − 1 + κ)

    without a prior (κ = 0) the sample variances, 0 for a class of one."""
    if prior.strength <= 0:
        return np.divide(squares, dof, out=np.zeros_like(squares), where=dof > 0)
    nu, pooled = dof.sum(), pooled_variance(squares, dof)
    if prior.shared_strength > 0:
        pooled = (nu * pooled + prior.shared_strength * prior.shared_variance) / (nu + prior.shared_strength)
    return (squares + prior.strength * pooled) / (dof + prior.strength)


@dataclasses.dataclass
class ActionModel:
    """PCA (first component) + one floored Gaussian per class, for one action."""

    classes: tuple
    pca: PCA
    means: np.ndarray
    variances: np.ndarray
    counts: np.ndarray
    floor: float
    pooled_variance: float   # s²_p: the within-class variance of the projections, before any prior

    @classmethod
    def fit(cls, X, labels, classes, noise_variance: float = 0.0,
            prior: VariancePrior = VariancePrior()) -> "ActionModel":
        """X: (n, D) flattened temporal tactile images of one action; labels: (n,) class names;
        noise_variance: the sensor's σ²_noise (``sensor_noise_variance``), a floor of every class variance;
        prior: the variance prior of the small-data protocol (``VariancePrior``).

        With κ > 0 each class variance is shrunk towards the pooled within-class variance s²_p of the
        action, itself moderated towards the shared s²₀ with κ₀ > 0 (``class_variances``).
        """
        X = np.asarray(X, float).reshape(len(X), -1)
        labels = np.asarray(labels)
        if len(X) < 2:
            raise ValueError("ActionModel.fit: needs at least 2 palpations of the action")
        pca = PCA(n_components=1, svd_solver="full")
        with np.errstate(divide="ignore", invalid="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # identical rows: explained_variance_ratio_ 0/0
            w = pca.fit_transform(X)[:, 0]
        floor = max(VARIANCE_FLOOR_FRACTION * float(np.var(w)), float(noise_variance), ABSOLUTE_FLOOR)
        groups = [w[labels == c] for c in classes]
        for c, wc in zip(classes, groups):
            if len(wc) == 0:
                raise ValueError(f"ActionModel.fit: no training palpation of class '{c}'")
        squares = np.array([float(np.sum((wc - wc.mean()) ** 2)) for wc in groups])   # (n_k − 1) s²_k
        dof = np.array([len(wc) - 1 for wc in groups], float)
        return cls(tuple(classes), pca, np.array([float(wc.mean()) for wc in groups]),
                   np.maximum(class_variances(squares, dof, prior), floor), np.array([len(wc) for wc in groups]),
                   floor, pooled_variance(squares, dof))

    def project(self, X) -> np.ndarray:
        X = np.asarray(X, float).reshape(len(X), -1)
        return self.pca.transform(X)[:, 0]

    def log_likelihood(self, X) -> np.ndarray:
        """(n, K) log p(w_i | C_k, A_m)."""
        w = self.project(X)
        return gaussian_logpdf(w[:, None], self.means[None, :], self.variances[None, :])

    def psi(self) -> np.ndarray:
        return confusion_matrix(self.means, self.variances)

    def benefit(self, priors=None) -> float:
        return unbiased_benefit(self.psi(), priors)

    def predict(self, X) -> np.ndarray:
        """Eq. 6: the class with the highest likelihood, per row."""
        return np.asarray(self.classes)[np.argmax(self.log_likelihood(X), axis=1)]


def classify_combined(models, samples) -> str:
    """Eq. 6 over several palpations of one site: ``samples`` pairs each model with its (n_i, D) rows;
    the log-likelihoods are summed over every palpation (and action) before the argmax."""
    total = None
    for model, X in zip(models, samples):
        ll = model.log_likelihood(X).sum(axis=0)
        total = ll if total is None else total + ll
    return models[0].classes[int(np.argmax(total))]


def accuracy(true_labels, predicted) -> float:
    """Eq. 7: (TP + TN) / N_C, i.e. the fraction classified correctly (any number of classes)."""
    true_labels, predicted = np.asarray(true_labels), np.asarray(predicted)
    if len(true_labels) == 0:
        raise ValueError("accuracy: no classification to score")
    return float(np.mean(true_labels == predicted))


# -- the search (seed Fig. 2 and Fig. 6) -----------------------------------------------------------------
@dataclasses.dataclass
class SearchResult:
    method: str
    actions: list          # action id chosen at each palpation iteration
    top_actions: list      # action top by B^u after each iteration
    accuracy: list         # held-out accuracy of that top action after each iteration
    benefits: np.ndarray   # (iterations, M) B^u after each iteration (NaN: not yet palpated)
    initial_pass: int      # iterations of the initial pass (one per action), the same for every method

    @property
    def best_accuracy(self) -> float:
        return float(max(self.accuracy))

    @property
    def final_accuracy(self) -> float:
        return float(self.accuracy[-1])

    @property
    def iterations_to_best(self) -> int:
        """Palpation iterations after the initial pass until the search reaches the accuracy it ends with
        and keeps it (0: within the pass).

        "Keeps it": with a few held-out palpations per class many actions score the same, and the top
        action of an early, noisy ranking can hit the final accuracy by chance and lose it again; what
        tells the searches apart is when their choice is settled. Both end with every training
        palpation used, so with the same model and the same final accuracy. Counted after the initial
        pass as the seed's Fig. 6 counts them: its Bayesian Exploration peaks after ~60 iterations with
        64 actions (and ~7 with the abdominal phantom's 20), fewer than an initial pass has.
        """
        below = np.flatnonzero(np.asarray(self.accuracy) < self.final_accuracy - 1e-12)
        settled = int(below[-1]) + 2 if len(below) else 1
        return max(0, settled - self.initial_pass)

    def as_dict(self) -> dict:
        return {"method": self.method, "iterations": len(self.accuracy), "initial_pass": self.initial_pass,
                "best_accuracy": self.best_accuracy, "final_accuracy": self.final_accuracy,
                "iterations_to_best": self.iterations_to_best, "accuracy": [float(a) for a in self.accuracy],
                "actions": [action_id(a) for a in self.actions],
                "top_actions": [action_id(a) for a in self.top_actions]}


def _search(method, train, test, classes, action_ids, iterations, rng, priors=None,
            noise_variance=0.0, prior: VariancePrior = VariancePrior()) -> SearchResult:
    """``train[a][c]``: (n, D) pool of training rows of action a, class c, consumed in order;
    ``test[a]``: (rows, labels) held-out palpations of action a."""
    m_count = len(action_ids)
    used = {a: 0 for a in action_ids}
    capacity = {a: min(len(train[a][c]) for c in classes) for a in action_ids}
    models: dict = {}
    acc_cache: dict = {}
    benefit = np.full(m_count, np.nan)
    chosen, tops, accs, benefit_rows = [], [], [], []
    order = list(action_ids)
    grid_cursor = 0
    for it in range(iterations):
        if it < m_count:                    # initial pass: every action once per class
            a = order[it]
        elif method == "grid":              # breadth-first: actions in order, round-robin
            a = None
            for _ in range(m_count):
                cand = order[grid_cursor % m_count]
                grid_cursor += 1
                if used[cand] < capacity[cand]:
                    a = cand
                    break
        else:                               # Bayesian Exploration: highest biased benefit B_m
            n = np.array([used[x] for x in order], float)
            score = biased_benefit(np.nan_to_num(benefit, nan=0.0), n)
            score[[used[x] >= capacity[x] for x in order]] = -np.inf
            best = np.flatnonzero(score == score.max()) if np.isfinite(score.max()) else []
            a = order[int(rng.choice(best))] if len(best) else None
        if a is None:
            break                           # every pool exhausted
        used[a] += 1
        k = used[a]
        X = np.concatenate([train[a][c][:k] for c in classes])
        y = np.repeat(np.asarray(classes), k)
        models[a] = ActionModel.fit(X, y, classes, noise_variance, prior)
        benefit[order.index(a)] = models[a].benefit(priors)
        acc_cache.pop(a, None)
        top = order[int(np.nanargmax(benefit))]
        if top not in acc_cache:
            rows, labels = test[top]
            acc_cache[top] = accuracy(labels, models[top].predict(rows))
        chosen.append(a)
        tops.append(top)
        accs.append(acc_cache[top])
        benefit_rows.append(benefit.copy())
    return SearchResult(method, chosen, tops, accs, np.array(benefit_rows), m_count)


def bayesian_exploration(train, test, classes, action_ids, iterations=None, seed=0, priors=None,
                         noise_variance=0.0, prior: VariancePrior = VariancePrior()) -> SearchResult:
    """Initial pass of every action once per class, then per iteration the action with the highest B_m
    (ties broken at random) palpates each class once more and its PDFs are updated."""
    iterations = iterations or sum(min(len(train[a][c]) for c in classes) for a in action_ids)
    return _search("bayesian", train, test, classes, list(action_ids), iterations,
                   np.random.default_rng(seed), priors, noise_variance, prior)


def grid_search(train, test, classes, action_ids, iterations=None, priors=None, noise_variance=0.0,
                prior: VariancePrior = VariancePrior()) -> SearchResult:
    """The baseline: the actions in order, round-robin (breadth first), one palpation per class each."""
    iterations = iterations or sum(min(len(train[a][c]) for c in classes) for a in action_ids)
    return _search("grid", train, test, classes, list(action_ids), iterations, np.random.default_rng(0), priors,
                   noise_variance, prior)


def split_indices(labels, actions, train_fraction=0.6, seed=0):
    """Per (class, action) shuffled split: (train_idx, test_idx) index arrays; ≥ 1 of each when n ≥ 2."""
    labels, actions = np.asarray(labels), np.asarray(actions)
    rng = np.random.default_rng(seed)
    train, test = [], []
    for a in np.unique(actions):
        for c in np.unique(labels):
            idx = np.flatnonzero((actions == a) & (labels == c))
            if len(idx) == 0:
                continue
            idx = rng.permutation(idx)
            n_train = int(round(train_fraction * len(idx)))
            if len(idx) >= 2:
                n_train = min(max(n_train, 1), len(idx) - 1)
            train.append(idx[:n_train])
            test.append(idx[n_train:])
    return np.sort(np.concatenate(train)), np.sort(np.concatenate(test))


def action_id(a):
    """An action id as JSON keeps it: an int, or the action's name."""
    return int(a) if isinstance(a, (int, np.integer)) else str(a)


def n_active(params) -> np.ndarray:
    """Number of non-zero motion parameters of each action (rows of ``action_params``)."""
    return np.count_nonzero(np.asarray(params, float), axis=1)


def isfinite_all(*values) -> bool:
    return all(math.isfinite(float(v)) for v in np.ravel(values))
