"""Truncated Fourier series approximator (paper §III-C-1, eq. 8).

The distance sampled on a regular grid over the periodic box is transformed with ``numpy.fft.fftn``
and only the ``n_coefficients`` largest-magnitude coefficients are kept. The kept set is closed under
conjugate symmetry (``F[−m] = conj F[m]`` for a real signal), so the series is real:

    d(q) = Σ_terms  a_t cos(m_t · (q − q0)) + b_t sin(m_t · (q − q0))

with ``a = 2 Re F[m]``, ``b = −2 Im F[m]`` for a conjugate pair and ``a = F[m]``, ``b = 0`` for a
self-conjugate coefficient (the mean, Nyquist rows), ``q0`` the grid origin.

**Counting.** ``n_coefficients`` counts *complex FFT coefficients* the way the spectrum holds them:
a conjugate pair counts 2, a self-conjugate coefficient 1; this equals the number of real
parameters. Groups are taken by decreasing magnitude while the total stays ≤ ``n_coefficients``
(the first group that does not fit ends the selection), so an even count with the mean kept may end
one below the request; ``n_params`` reports the exact count.
"""

from __future__ import annotations

import math
from typing import Any

import casadi
import numpy as np

from hybrid_collision.approximators.base import Approximator
from hybrid_collision.errors import InputError, ModelFileError
from hybrid_collision.validation import positive_int

_BLOCK = 8192
_GRID_TOL = 1e-9


class FourierApproximator(Approximator):
    """K largest coefficients of the n-D FFT of a grid-sampled distance (all joints periodic)."""

    method = "fourier"

    def __init__(self, n_coefficients: int = 112, *, periodic=None, box=None):
        super().__init__(periodic=periodic, box=box)
        self.n_coefficients = positive_int(n_coefficients, "n_coefficients")
        if self.periodic is not None and not all(self.periodic):
            raise InputError("the Fourier approximator needs every joint periodic (box width 2π); use mlp or svr")
        self.frequencies_ = np.zeros((0, 0), dtype=np.int64)
        self.cos_coef_ = np.zeros(0)
        self.sin_coef_ = np.zeros(0)
        self.origin_ = np.zeros(0)
        self.grid_shape_: tuple[int, ...] = ()

    # -- fitting --------------------------------------------------------------------------
    def fit_grid(self, values, origin=None) -> "FourierApproximator":
        """Fit on ``values`` of shape (n_1, …, n_k): ``values[i_1, …, i_k]`` is the distance at
        ``origin + 2π (i_1/n_1, …, i_k/n_k)`` (``origin`` defaults to the box's lower corner)."""
        values = np.asarray(values, dtype=np.float64)
        if values.ndim < 1 or min(values.shape) < 2:
            raise InputError(f"values must be a k-D grid with ≥ 2 points per axis, got shape {values.shape}")
        if not np.all(np.isfinite(values)):
            raise InputError("values contains NaN or inf")
        fm = self._setup_features(values.ndim)
        if not all(fm.periodic):
            self.features_ = None
            raise InputError("the Fourier approximator needs every joint periodic (box width 2π); use mlp or svr")
        origin = fm.box[:, 0].copy() if origin is None else np.asarray(origin, dtype=np.float64).reshape(-1)
        if origin.shape != (values.ndim,) or not np.all(np.isfinite(origin)):
            self.features_ = None
            raise InputError(f"origin must be {values.ndim} finite numbers, got {origin!r}")
        spectrum = np.fft.fftn(values) / values.size
        self._select(spectrum)
        self.origin_ = origin
        self.grid_shape_ = tuple(int(n) for n in values.shape)
        return self

    needs_grid = True

    def fit_dataset(self, dataset) -> "FourierApproximator":
        """Fit on the dataset's grid (:meth:`fit_grid`)."""
        grid = getattr(dataset, "grid", None)
        if grid is None:
            raise InputError("the Fourier approximator needs the dataset's grid: sample it with a grid")
        return self.fit_grid(np.asarray(grid.d, dtype=np.float64), origin=[float(a[0]) for a in grid.axes])

    def fit(self, q, d, sample_weight=None) -> "FourierApproximator":
        """Fit on grid-ordered samples: ``q`` (N, k) must be a full regular grid of step 2π/n_j
        along each axis (any row order); see :meth:`fit_grid` for the array form."""
        if sample_weight is not None:
            raise InputError("the Fourier approximator takes no sample_weight (it interpolates a grid)")
        q, d, _ = self._check_fit_data(q, d, None)
        origin, shape, index = grid_index(q)
        values = np.empty(shape)
        values[index] = d
        return self.fit_grid(values, origin=origin)

    def _select(self, spectrum: np.ndarray) -> None:
        shape = np.array(spectrum.shape)
        flat = spectrum.ravel()
        idx = np.indices(spectrum.shape).reshape(len(shape), -1).T  # (N, k)
        partner = (-idx) % shape
        flat_partner = np.ravel_multi_index(partner.T, spectrum.shape)
        own = np.arange(len(flat))
        rep = own <= flat_partner  # one representative per conjugate group
        size = np.where(own == flat_partner, 1, 2)
        cand = own[rep]
        mags = np.abs(flat[cand])
        order = cand[np.lexsort((cand, -mags))]  # decreasing magnitude, ties by index
        kept, total = [], 0
        for i in order:
            if total + size[i] > self.n_coefficients:
                break
            kept.append(i)
            total += size[i]
        kept = np.array(kept, dtype=np.int64)
        signed = np.where(idx[kept] <= shape // 2, idx[kept], idx[kept] - shape)
        # Nyquist components (n even, index n/2) map to −n/2 (numpy.fft.fftfreq convention)
        signed = np.where((shape % 2 == 0) & (idx[kept] == shape // 2), -(shape // 2), signed)
        c = flat[kept]
        pair = size[kept] == 2
        self.frequencies_ = signed.astype(np.int64)
        self.cos_coef_ = np.where(pair, 2.0 * c.real, c.real)
        self.sin_coef_ = np.where(pair, -2.0 * c.imag, 0.0)

    # -- evaluation -----------------------------------------------------------------------
    def _phase(self, q):
        return (q - self.origin_) @ self.frequencies_.T.astype(np.float64)

    def _raw(self, q):
        out = np.empty(len(q))
        for i in range(0, len(q), _BLOCK):
            ph = self._phase(q[i : i + _BLOCK])
            out[i : i + _BLOCK] = np.cos(ph) @ self.cos_coef_ + np.sin(ph) @ self.sin_coef_
        return out

    def _grad(self, q):
        out = np.empty(q.shape)
        m = self.frequencies_.astype(np.float64)
        for i in range(0, len(q), _BLOCK):
            ph = self._phase(q[i : i + _BLOCK])
            w = -np.sin(ph) * self.cos_coef_ + np.cos(ph) * self.sin_coef_
            out[i : i + _BLOCK] = w @ m
        return out

    def _casadi_phase(self, q_col):
        return casadi.mtimes(casadi.DM(self.frequencies_.astype(np.float64)), q_col - casadi.DM(self.origin_))

    def _casadi_raw(self, q_col):
        ph = self._casadi_phase(q_col)
        sin_terms = np.flatnonzero(self.sin_coef_ != 0.0)
        value = casadi.dot(casadi.DM(self.cos_coef_), casadi.cos(ph))
        if len(sin_terms):
            value += casadi.dot(casadi.DM(self.sin_coef_[sin_terms]), casadi.sin(ph[sin_terms.tolist()]))
        return value

    def _casadi_grad(self, q_col):
        ph = self._casadi_phase(q_col)
        w = -casadi.sin(ph) * casadi.DM(self.cos_coef_) + casadi.cos(ph) * casadi.DM(self.sin_coef_)
        return casadi.mtimes(casadi.DM(self.frequencies_.astype(np.float64)).T, w)

    # -- description ----------------------------------------------------------------------
    @property
    def n_terms(self) -> int:
        """Number of real cos/sin terms in the series."""
        return int(len(self.cos_coef_))

    @property
    def n_params(self) -> int:
        self._require_fitted()
        return int(2 * self.n_terms - np.count_nonzero(self._self_conjugate()))

    def _self_conjugate(self) -> np.ndarray:
        shape = np.array(self.grid_shape_)
        f = self.frequencies_
        return np.all((f == 0) | ((shape % 2 == 0) & (np.abs(f) == shape // 2)), axis=1)

    @property
    def architecture(self) -> str:
        return f"{self.n_params} coeffs"

    def cost(self) -> tuple[int, int]:
        self._require_fitted()
        k, t = self.n_dims, self.n_terms
        return t * (2 * k + 4 + 3 + 2 * k), 2 * t

    # -- persistence ----------------------------------------------------------------------
    def _get_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        arrays = {
            "frequencies": self.frequencies_,
            "cos_coef": self.cos_coef_,
            "sin_coef": self.sin_coef_,
            "origin": self.origin_,
        }
        return {"grid_shape": list(self.grid_shape_)}, arrays

    def _set_state(self, state, arrays) -> None:
        k = self.features_.n_dims
        f, a, b, o = arrays["frequencies"], arrays["cos_coef"], arrays["sin_coef"], arrays["origin"]
        shape = tuple(int(n) for n in state["grid_shape"])
        if f.ndim != 2 or f.shape[1] != k or f.dtype.kind != "i" or a.shape != (len(f),) or b.shape != a.shape:
            raise ModelFileError(f"Fourier file has frequencies {f.shape} and coefficients {a.shape}/{b.shape}")
        if o.shape != (k,) or len(shape) != k or min(shape) < 2:
            raise ModelFileError(f"Fourier file has origin {o.shape} and grid shape {shape}; expected {k} entries")
        if not all(np.all(np.isfinite(x)) for x in (a, b, o)):
            raise ModelFileError("Fourier file holds non-finite values")
        self.frequencies_, self.cos_coef_, self.sin_coef_, self.origin_ = f.astype(np.int64), a, b, o
        self.grid_shape_ = shape


def grid_index(q: np.ndarray) -> tuple[np.ndarray, tuple[int, ...], tuple[np.ndarray, ...]]:
    """For rows ``q`` (N, k) forming a full regular periodic grid (step 2π/n_j), return the
    origin, the grid shape and the index of every row; InputError if they do not."""
    origin, shape, index = [], [], []
    for j in range(q.shape[1]):
        u = np.unique(q[:, j])
        n = len(u)
        step = 2.0 * math.pi / n
        if n < 2 or np.max(np.abs(np.diff(u) - step)) > _GRID_TOL * max(1.0, n):
            raise InputError(
                f"column {j} of q is not a regular periodic grid (found {n} distinct values, expected "
                f"step 2π/{n}); give grid-ordered data or use fit_grid(values)"
            )
        origin.append(u[0])
        shape.append(n)
        index.append(np.rint((q[:, j] - u[0]) / step).astype(np.int64))
    if int(np.prod(shape)) != len(q):
        raise InputError(f"q has {len(q)} rows but its axes span a {'×'.join(map(str, shape))} grid; the grid must be complete")
    flat = np.ravel_multi_index(tuple(index), shape)
    if len(np.unique(flat)) != len(q):
        raise InputError("q repeats grid points; each grid point must appear once")
    return np.array(origin), tuple(shape), tuple(index)
