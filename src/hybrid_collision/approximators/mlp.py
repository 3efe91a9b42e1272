"""Multi-layer perceptron approximator (paper §III-C-3).

``d(q) = W_L ᵀ tanh(… tanh(W_1ᵀ x(q) + b_1) …) + b_L`` with ``x(q)`` the cos/sin input map
(:mod:`~hybrid_collision.approximators.features`), any number of tanh hidden layers and a linear
output. Trained by scikit-learn's ``MLPRegressor`` with full-batch L-BFGS; the weights are then
copied out (the target standardisation folded into the last layer), so evaluation, gradient and
CasADi expression are this module's own and exact for any depth.
"""

from __future__ import annotations

import warnings
from typing import Any, Sequence

import casadi
import numpy as np
from sklearn.exceptions import ConvergenceWarning
from sklearn.neural_network import MLPRegressor
from threadpoolctl import threadpool_limits

from hybrid_collision.approximators.base import Approximator, clip_pair, clip_target
from hybrid_collision.training.lost_range_tuning import LostRangeTuning, tune_lost_range
from hybrid_collision.approximators.network import mlp_forward
from hybrid_collision.training.tangent_penalty import surface_tangents
from hybrid_collision.training.weights import subsample_saturated, surface_weights
from hybrid_collision.errors import InputError, ModelFileError
from hybrid_collision.logs import progress_bar
from hybrid_collision.validation import as_finite_array, int_at_least, positive_int

SELECTIONS = ("conservative", "rmse")


def _tune_stages(tune_iter) -> int | tuple[int, ...]:
    """``tune_iter`` as an int, or a tuple of ints for several L-BFGS runs (each ≥ 0)."""
    if isinstance(tune_iter, (list, tuple)):
        if not tune_iter:
            raise InputError("tune_iter must be a count or a non-empty sequence of counts, got []")
        name = "tune_iter" if len(tune_iter) == 1 else "every tune_iter entry"
        stages = tuple(int_at_least(n, name, 0) for n in tune_iter)
        return stages[0] if len(stages) == 1 else stages
    return int_at_least(tune_iter, "tune_iter", 0)


def _hidden_tuple(hidden) -> tuple[int, ...]:
    if isinstance(hidden, (int, np.integer)) and not isinstance(hidden, bool):
        hidden = (int(hidden),)
    try:
        out = tuple(int(h) for h in hidden)
    except (TypeError, ValueError):
        raise InputError(f"hidden must be a list of layer widths, e.g. [8] or [48, 18], got {hidden!r}") from None
    if not out or any(h < 1 for h in out) or any(float(h) != float(g) for h, g in zip(out, hidden)):
        raise InputError(f"hidden must be a non-empty list of positive integers, got {hidden!r}")
    return out


def parse_architecture(arch: str) -> tuple[int, tuple[int, ...]]:
    """``"[4,8,1]"`` → (4, (8,)): input width (cos/sin features) and hidden widths."""
    try:
        sizes = [int(s) for s in arch.strip().strip("[]").split(",")]
    except (AttributeError, ValueError):
        raise InputError(f"architecture must look like '[4,8,1]', got {arch!r}") from None
    if len(sizes) < 3 or sizes[-1] != 1 or min(sizes) < 1:
        raise InputError(f"architecture must be [inputs, hidden..., 1] with ≥ 1 hidden layer, got {arch!r}")
    return sizes[0], tuple(sizes[1:-1])


def conservative_score(raw: np.ndarray, d: np.ndarray) -> float:
    """Lost-range proxy on labelled samples: shift so that no d ≤ 0 sample is predicted free, then
    the fraction of d > 0 samples predicted in collision (lower is better)."""
    coll = d <= 0.0
    if not np.any(coll) or np.all(coll):
        return float("nan")
    offset = raw[coll].max()
    return float(np.mean(raw[~coll] - offset <= 0.0))


class MLPApproximator(Approximator):
    """tanh MLP on ``[cos q, sin q]`` (scaled q for bounded joints), L-BFGS full batch.

    Parameters
    ----------
    hidden: widths of the hidden layers, e.g. ``(8,)``, ``(20,)``, ``(48, 18)``.
    periodic, box: per-joint periodicity and [low, high] box (default: all periodic, [-π, π]).
    alpha: L2 penalty of ``MLPRegressor`` (0 = plain squared error, the paper's loss).
    max_iter: total L-BFGS iterations per restart (run in chunks of ``chunk`` with warm start, so
        the progress bar can move; the chunking is part of the deterministic recipe).
    tol: L-BFGS gradient tolerance (``MLPRegressor.tol``).
    seed: ``random_state`` of the weight initialisation; restart r uses ``seed + r``.
    standardize: fit the standardised target (its mean/std folded back into the output layer).
    clip: ``(low, high)`` saturation of the target (either bound may be None; ``None``, ``[]`` or
        ``False`` for no clip): the fit approximates ``clip(d, low, high)``, putting the network's capacity near the surface.
        The prediction is then only faithful inside (low, high). Default (−0.3, 0.5) rad: a safety
        controller with d0 = 0.2 rad sees the true dS.
    surface_weight: without an explicit ``sample_weight``, weight the samples by
        ``1 / (surface_weight + |d|)`` (:func:`~hybrid_collision.training.weights.surface_weights`);
        None = uniform weights (the paper's plain squared error).
    n_restarts: independent initialisations; the best by ``selection`` on the selection set is kept.
    selection: ``"conservative"`` (lost-range proxy: offset from the d ≤ 0 samples, fraction of
        d > 0 samples then predicted in collision) or ``"rmse"``.
    validation_fraction: share of the samples held out (seeded) to score restarts; 0 scores on
        the training samples themselves (tiny nets hardly overfit).
    tune_iter: L-BFGS iterations of the *lost-range tuning* that follows the fit (0 = off; a
        sequence, e.g. ``(8000, 2000)``, runs L-BFGS once per entry, each run restarted, without its
        curvature memory, from the last one's weights;
        :mod:`~hybrid_collision.training.lost_range_tuning`): squared error + ``tune_weight`` ×
        a smooth count of the free samples (d < ``tune_band``) at or below a soft maximum
        (temperature ``tune_temperature``) of the colliding ones, logistic width ``tune_softness``,
        + ``tune_depth_weight`` × a soft hinge on how far below it they lie (both measured from
        ``tune_margin`` rad above the soft maximum); with
        ``tune_tangent_weight`` > 0, + that weight × the fit's mean squared derivative along the
        collision surface at the surface samples (:meth:`fit`'s ``surface`` and ``surface_normal``).
    tune_threads: threads of the tuning's passes over the rows (the same model for any number; the
        squared-error fit stays on one thread).
    refine_rounds: rounds of *boundary reweighting* after the first fit (0 = off). Each round
        takes the conservative threshold τ = max prediction over the d ≤ 0 samples, marks every
        sample on the wrong side of τ ± ``refine_margin`` (colliding with prediction > τ − margin,
        free with prediction < τ + margin), raises its weight, and continues L-BFGS for
        ``refine_iter`` iterations (default max_iter / 3) from the current weights. It spends
        capacity where the lost range is decided — the max error on the colliding side and the
        free points the shift would swallow — instead of on the RMSE.
    refine_mode, refine_factor: ``"additive"`` (default) adds (factor − 1) × the initial weight
        per round a sample is marked; ``"multiplicative"`` multiplies its weight by the factor
        (more aggressive, distorts dS more).
    max_samples: train on at most this many samples (None = all): beyond it, a seeded share of the
        samples whose target the clip saturates is dropped and the kept ones reweighted
        (:func:`~hybrid_collision.training.weights.subsample_saturated`). The far field costs
        L-BFGS time and dilutes the surface emphasis: fewer samples train faster and lose less range
        (benchmarks/approximator_probe.md).
    chunk: L-BFGS iterations per warm-started ``MLPRegressor.fit`` call.
    progress: a tqdm bar on stderr (True), nothing (False), or None: a bar on a terminal and log lines
        with the elapsed time and the time left elsewhere (:func:`~hybrid_collision.logs.progress_bar`).

    The defaults are the recipe measured best for the lost range of motion
    (benchmarks/approximator_probe.md); ``clip=None, surface_weight=None, tune_iter=0`` is the
    paper's plain squared-error fit.
    """

    method = "mlp"

    def __init__(
        self,
        hidden: Sequence[int] = (8,),
        *,
        periodic=None,
        box=None,
        alpha: float = 0.0,
        max_iter: int = 3000,
        tol: float = 1e-9,
        seed: int = 0,
        standardize: bool = True,
        clip=(-0.3, 0.5),
        surface_weight: float | None = 0.05,
        n_restarts: int = 1,
        selection: str = "conservative",
        validation_fraction: float = 0.0,
        tune_iter: int | Sequence[int] = LostRangeTuning.iterations,
        tune_weight: float = LostRangeTuning.weight,
        tune_softness: float = LostRangeTuning.softness,
        tune_temperature: float = LostRangeTuning.temperature,
        tune_band: float = LostRangeTuning.band,
        tune_depth_weight: float = LostRangeTuning.depth_weight,
        tune_tangent_weight: float = LostRangeTuning.tangent_weight,
        tune_margin: float = LostRangeTuning.margin,
        tune_threads: int = 1,
        refine_rounds: int = 0,
        refine_margin: float = 0.01,
        refine_factor: float = 3.0,
        refine_iter: int | None = None,
        refine_mode: str = "additive",
        max_samples: int | None = 50_000,
        chunk: int = 500,
        progress: bool | None = False,
    ):
        super().__init__(periodic=periodic, box=box)
        self.hidden = _hidden_tuple(hidden)
        self.alpha = float(alpha)
        self.max_iter = positive_int(max_iter, "max_iter")
        self.tol = float(tol)
        self.seed = int(seed)
        self.standardize = bool(standardize)
        no_clip = clip is None or clip is False or (isinstance(clip, (list, tuple)) and len(clip) == 0)
        self.clip = None if no_clip else clip_pair(clip)  # [] / false: none (TOML has no null)
        self.n_restarts = positive_int(n_restarts, "n_restarts")
        self.selection = str(selection)
        self.validation_fraction = float(validation_fraction)
        self.tune_iter = _tune_stages(tune_iter)
        self.tune_weight = float(tune_weight)
        self.tune_softness, self.tune_temperature, self.tune_band = (
            float(tune_softness), float(tune_temperature), float(tune_band))
        self.tune_depth_weight = float(tune_depth_weight)
        self.tune_tangent_weight = float(tune_tangent_weight)
        self.tune_margin = float(tune_margin)
        self.tunings  # validates the tuning settings
        self.tune_threads = positive_int(tune_threads, "tune_threads")
        self.refine_rounds = int_at_least(refine_rounds, "refine_rounds", 0)
        self.refine_margin = float(refine_margin)
        self.refine_factor = float(refine_factor)
        self.refine_iter = None if refine_iter is None else positive_int(refine_iter, "refine_iter")
        self.surface_weight = None if surface_weight in (None, 0, False) else float(surface_weight)
        if self.surface_weight is not None and not self.surface_weight > 0:
            raise InputError(f"surface_weight must be a positive scale (rad) or None, got {surface_weight!r}")
        self.refine_mode = str(refine_mode)
        if self.refine_mode not in ("multiplicative", "additive"):
            raise InputError(f"refine_mode must be 'multiplicative' or 'additive', got {refine_mode!r}")
        self.chunk = positive_int(chunk, "chunk")
        self.max_samples = None if max_samples is None else positive_int(max_samples, "max_samples (or None)")
        self.progress = None if progress is None else bool(progress)
        if self.alpha < 0 or self.tol <= 0:
            raise InputError(f"need alpha ≥ 0 and tol > 0, got alpha={alpha!r}, tol={tol!r}")
        if self.refine_margin < 0 or self.refine_factor < 1:
            raise InputError(f"need refine_margin ≥ 0 and refine_factor ≥ 1, got {refine_margin!r}, {refine_factor!r}")
        if self.selection not in SELECTIONS:
            raise InputError(f"selection must be one of {SELECTIONS}, got {selection!r}")
        if not 0.0 <= self.validation_fraction < 1.0:
            raise InputError(f"validation_fraction must be in [0, 1), got {validation_fraction!r}")
        self.weights_: list[np.ndarray] = []
        self.biases_: list[np.ndarray] = []
        self.n_iter_: int = 0
        self.restart_scores_: list[float] = []

    @property
    def tunings(self) -> tuple[LostRangeTuning, ...]:
        """The lost-range tuning settings (``tune_*`` parameters), one per L-BFGS run of ``tune_iter``."""
        stages = (self.tune_iter,) if isinstance(self.tune_iter, int) else self.tune_iter
        return tuple(LostRangeTuning(n, self.tune_weight, self.tune_softness, self.tune_temperature, self.tune_band,
                                     self.tune_depth_weight, self.tune_tangent_weight, self.tune_margin)
                     for n in stages)

    @property
    def _refine_iter(self) -> int:
        return max(1, self.max_iter // 3) if self.refine_iter is None else self.refine_iter

    @classmethod
    def from_architecture(cls, arch: str, **kwargs) -> "MLPApproximator":
        """Build from the paper's notation, e.g. ``"[4,20,1]"`` or ``"[6,48,18,1]"``."""
        n_in, hidden = parse_architecture(arch)
        approx = cls(hidden, **kwargs)
        approx._arch_inputs = n_in
        return approx

    # -- training -------------------------------------------------------------------------
    def target(self, d: np.ndarray) -> np.ndarray:
        """The training target: ``d``, saturated by ``clip`` if set."""
        return clip_target(d, self.clip)

    def training_set(self, q, d, sample_weight=None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
        """What :meth:`fit` trains on: (features, clipped target, dS, weights) of the kept rows
        (``max_samples``), the weights defaulting to the surface weights. Sets up the feature map."""
        q, d, sample_weight = self._check_fit_data(q, d, sample_weight)
        if sample_weight is None and self.surface_weight is not None:
            sample_weight = surface_weights(d, self.surface_weight)
        fm = self._setup_features(q.shape[1])
        n_in = getattr(self, "_arch_inputs", None)
        if n_in is not None and n_in != fm.n_features:
            self.features_ = None
            raise InputError(
                f"architecture starts with {n_in} inputs but these joints give {fm.n_features} features "
                f"(2 per periodic joint, 1 per bounded joint)"
            )
        if self.max_samples is not None:
            rows, sample_weight = subsample_saturated(self.target(d), self.clip, sample_weight, self.max_samples,
                                                      self.seed)
            q, d = q[rows], d[rows]
        return fm.transform(q), self.target(d), d, sample_weight

    def fit(self, q, d, sample_weight=None, *, surface=None, surface_normal=None) -> "MLPApproximator":
        """Fit on configurations ``q`` (N, k) and signed distances ``d`` (N,); ``surface`` (M, k)
        points on the collision surface and their ``surface_normal`` (M, k) feed the tuning's
        tangent penalty (``tune_tangent_weight`` > 0, which needs them)."""
        x, t, d, sample_weight = self.training_set(q, d, sample_weight)
        fm = self.features_
        tangents = None
        if (surface is None) != (surface_normal is None):
            raise InputError("fit needs both surface and surface_normal, or neither")
        if surface is not None:
            k = fm.n_dims
            tangents = surface_tangents(fm, as_finite_array(surface, "surface", k),
                                        as_finite_array(surface_normal, "surface_normal", k))
        mu, sigma = (float(t.mean()), float(t.std())) if self.standardize else (0.0, 1.0)
        if sigma <= 0.0:
            sigma = 1.0
        y = (t - mu) / sigma

        n = len(d)
        if self.validation_fraction > 0 and self.n_restarts > 1:
            perm = np.random.default_rng(self.seed).permutation(n)
            n_val = max(1, int(round(self.validation_fraction * n)))
            val, tr = perm[:n_val], np.sort(perm[n_val:])
        else:
            tr = val = np.arange(n)
        sw_tr = None if sample_weight is None else sample_weight[tr]

        best = None
        self.restart_scores_ = []
        bar = progress_bar(
            self.progress,
            f"MLP {self._arch_string(fm.n_features)}",
            total=(self.max_iter + self.refine_rounds * self._refine_iter
                   + sum(t.iterations for t in self.tunings)) * self.n_restarts,
            unit="iterations",
        )
        # one BLAS thread: faster for these tiny matrices on a shared machine, and reproducible sums
        with bar, threadpool_limits(1):
            for r in range(self.n_restarts):
                restart = f"restart {r + 1}/{self.n_restarts}, " if self.n_restarts > 1 else ""
                bar.set_postfix_str(restart + "squared-error fit")
                reg, n_iter = self._train_one(x[tr], y[tr], sw_tr, d[tr], (mu, sigma), self.seed + r, bar)
                weights, biases = self._fold(reg, mu, sigma)
                if any(stage.iterations for stage in self.tunings):
                    bar.set_postfix_str(restart + "lost-range tuning")
                weights, biases, n_tune = tune_lost_range(
                    weights, biases, x[tr], t[tr], d[tr], sw_tr, self.tunings, callback=lambda: bar.update(1),
                    tangents=tangents, threads=self.tune_threads,
                )
                bar.update(sum(stage.iterations for stage in self.tunings) - n_tune)
                n_iter += n_tune
                raw = self._forward(x[val], weights, biases)[0]
                rmse = float(np.sqrt(np.mean((raw - t[val]) ** 2)))
                if self.selection == "conservative":
                    score = conservative_score(raw, d[val])
                    key = (np.inf if np.isnan(score) else score, rmse)
                else:
                    score, key = rmse, (rmse, 0.0)
                self.restart_scores_.append(float(score))
                if best is None or key < best[0]:
                    best = (key, weights, biases, n_iter)
        _, self.weights_, self.biases_, self.n_iter_ = best
        return self

    def fit_dataset(self, dataset) -> "MLPApproximator":
        """Fit on the dataset's samples, and its surface samples and normals for the tangent penalty."""
        q, d = np.asarray(dataset.q, dtype=np.float64), np.asarray(dataset.d, dtype=np.float64)
        if self.tune_tangent_weight > 0:
            return self.fit(q, d, surface=dataset.surface, surface_normal=dataset.surface_normal)
        return self.fit(q, d)

    def _train_one(self, x, y, sample_weight, d, scale, seed, bar) -> tuple[MLPRegressor, int]:
        reg = MLPRegressor(
            hidden_layer_sizes=self.hidden,
            activation="tanh",
            solver="lbfgs",
            alpha=self.alpha,
            tol=self.tol,
            max_iter=self.chunk,
            max_fun=10**9,
            random_state=seed,
            warm_start=True,
        )
        done = self._lbfgs(reg, x, y, sample_weight, self.max_iter, bar)
        if self.refine_rounds:
            w0 = np.ones(len(y)) if sample_weight is None else sample_weight / sample_weight.mean()
            w = w0.copy()
            hits = np.zeros(len(y))
            coll = d <= 0.0
            mu, sigma = scale
            for _ in range(self.refine_rounds):
                if not coll.any() or coll.all():
                    break
                pred = reg.predict(x) * sigma + mu
                tau = pred[coll].max()
                wrong = (coll & (pred > tau - self.refine_margin)) | (~coll & (pred < tau + self.refine_margin))
                if self.refine_mode == "multiplicative":
                    w = np.where(wrong, w * self.refine_factor, w)
                else:
                    hits += wrong
                    w = w0 * (1.0 + (self.refine_factor - 1.0) * hits)
                w /= w.mean()
                done += self._lbfgs(reg, x, y, w, self._refine_iter, bar)
        return reg, done

    def _lbfgs(self, reg: MLPRegressor, x, y, sample_weight, n_iter: int, bar) -> int:
        """Up to ``n_iter`` L-BFGS iterations in warm-started chunks; stops when a chunk converges."""
        done = 0
        while done < n_iter:
            reg.max_iter = min(self.chunk, n_iter - done)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ConvergenceWarning)
                reg.fit(x, y, sample_weight=sample_weight)
            done += reg.n_iter_
            bar.update(reg.n_iter_)
            if reg.n_iter_ < reg.max_iter:  # converged (gtol / ftol) before the chunk's end
                bar.update(n_iter - done)
                break
        return done

    @staticmethod
    def _fold(reg: MLPRegressor, mu: float, sigma: float) -> tuple[list[np.ndarray], list[np.ndarray]]:
        weights = [np.array(w, dtype=np.float64) for w in reg.coefs_]
        biases = [np.array(b, dtype=np.float64) for b in reg.intercepts_]
        weights[-1] = weights[-1] * sigma
        biases[-1] = biases[-1] * sigma + mu
        return weights, biases

    # -- evaluation -----------------------------------------------------------------------
    _forward = staticmethod(mlp_forward)

    def _raw(self, q):
        return self._forward(self.features_.transform(q), self.weights_, self.biases_)[0]

    def _raw_and_grad(self, q):
        out, acts = self._forward(self.features_.transform(q), self.weights_, self.biases_)
        g = np.broadcast_to(self.weights_[-1][:, 0], acts[-1].shape)
        for w, h in zip(self.weights_[-2::-1], acts[:0:-1]):
            g = (g * (1.0 - h * h)) @ w.T
        return out, self.features_.chain(q, g)

    def _grad(self, q):
        return self._raw_and_grad(q)[1]

    def _casadi_layers(self, q_col):
        h = self.features_.to_casadi(q_col)
        acts = []
        for w, b in zip(self.weights_[:-1], self.biases_[:-1]):
            h = casadi.tanh(casadi.mtimes(casadi.DM(w.T), h) + casadi.DM(b))
            acts.append(h)
        return h, acts

    def _casadi_raw(self, q_col):
        h, _ = self._casadi_layers(q_col)
        return casadi.mtimes(casadi.DM(self.weights_[-1].T), h) + float(self.biases_[-1][0])

    def _casadi_grad(self, q_col):
        _, acts = self._casadi_layers(q_col)
        g = casadi.DM(self.weights_[-1])
        for w, h in zip(self.weights_[-2::-1], acts[::-1]):
            g = casadi.mtimes(casadi.DM(w), g * (1.0 - h * h))
        return self.features_.chain_to_casadi(q_col, g)

    # -- description ----------------------------------------------------------------------
    def _arch_string(self, n_features: int) -> str:
        return "[" + ",".join(str(s) for s in (n_features, *self.hidden, 1)) + "]"

    @property
    def architecture(self) -> str:
        return self._arch_string(self._require_fitted().n_features)

    @property
    def n_params(self) -> int:
        self._require_fitted()
        return int(sum(w.size + b.size for w, b in zip(self.weights_, self.biases_)))

    def cost(self) -> tuple[int, int]:
        fm = self._require_fitted()
        sizes = [fm.n_features, *self.hidden, 1]
        fwd = sum(2 * a * b for a, b in zip(sizes[:-1], sizes[1:]))
        back = sum(2 * a * b for a, b in zip(sizes[:-2], sizes[1:-1])) + 3 * sum(self.hidden)
        f_ops, f_trans = fm.cost()
        return fwd + back + f_ops, sum(self.hidden) + f_trans

    # -- persistence ----------------------------------------------------------------------
    def _get_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        arrays = {}
        for i, (w, b) in enumerate(zip(self.weights_, self.biases_)):
            arrays[f"W{i}"], arrays[f"b{i}"] = w, b
        return {"n_layers": len(self.weights_), "n_iter": int(self.n_iter_)}, arrays

    def _set_state(self, state, arrays) -> None:
        n_layers = int(state["n_layers"])
        sizes = [self.features_.n_features, *self.hidden, 1]
        if n_layers != len(sizes) - 1:
            raise ModelFileError(f"MLP file has {n_layers} layers but hidden={list(self.hidden)} needs {len(sizes) - 1}")
        self.weights_, self.biases_ = [], []
        for i in range(n_layers):
            w, b = arrays[f"W{i}"], arrays[f"b{i}"]
            if w.shape != (sizes[i], sizes[i + 1]) or b.shape != (sizes[i + 1],) or w.dtype != np.float64:
                raise ModelFileError(
                    f"MLP layer {i} has shapes {w.shape}/{b.shape}, expected {(sizes[i], sizes[i + 1])}/{(sizes[i + 1],)}"
                )
            if not (np.all(np.isfinite(w)) and np.all(np.isfinite(b))):
                raise ModelFileError(f"MLP layer {i} holds non-finite weights")
            self.weights_.append(w)
            self.biases_.append(b)
        self.n_iter_ = int(state.get("n_iter", 0))
