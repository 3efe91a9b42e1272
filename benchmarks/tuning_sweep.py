"""Sweep the lost-range tuning's settings from one shared scikit-learn fit.

The squared-error fit is the slow, seed-dependent part; the tuning and the search calibration
after it are cheap in 2-D. This script fits once per (dataset, hidden, seed) — cached in
``--cache-dir`` — then, for every variant, runs only the tuning (:func:`tune_lost_range`) and the search
calibration, and prints one JSON line: lost range and false negatives on the dataset's grid,
offset (search), plain shift and the tuned fit's soft maximum τ over the colliding rows, RMSE in the |dS| ≤ 0.3 band, seconds.

    .venv/bin/python benchmarks/tuning_sweep.py ds.npz --hidden 20 --seed 0 \\
        '{"label": "default"}' '{"label": "T0.5m", "temperature": 0.0005}'

``--plain`` screens variants in seconds instead of minutes: the paper's plain shift (max over the colliding
samples and surface points, no search; it can leave grid false negatives, which are printed) replaces the
search calibration. It is only a screen: where a fit rises between the surface samples the search charges far
more (3-D [6,48,18,1], 8000 tuning iterations: 0.72 % plain, 1.28 % searched), so confirm a winner without it.
``--heldout OTHER.npz`` is a closer screen at the same speed: the plain shift raised to the fit's maximum over
another sampling of the same pair (its surface samples and their colliding ends), a stand-in for the search's
maximum over S between this dataset's samples. On the 3-D quick set, with the paper-size dataset as the other
sampling, it lands 0.05–0.09 % below the search (1.33 against 1.38 %, 1.74 against 1.79 %, 0.96 against 1.02 %,
0.86 against 0.94 %).
``--tune-on-grid MAX_ROWS`` asks how low a fit of this shape can go at all: the tuning trains on the dataset's
own grid (the test set; its saturated rows subsampled as ``max_samples`` does in training, with MAX_ROWS in its
place) instead of its samples. Every line also prints the lost range at the grid shift, the fit's maximum over
the colliding grid nodes: a conservative calibration of that fit cannot charge less, so with ``--tune-on-grid``
that figure is an optimistic bound, not a result.

A variant is a JSON object of :class:`LostRangeTuning` fields, plus ``"label"`` and optionally
``"stages"``: a list of overrides run one after the other from the previous stage's weights.
``--save-dir DIR`` keeps each variant's tuned and calibrated model as ``DIR/<label>.npz`` (an approximator file,
``load_approximator``), so a long run can be inspected or reused later.
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits
from tqdm.auto import tqdm

from hybrid_collision.approximators import MLPApproximator, load_approximator
from hybrid_collision.training.lost_range_tuning import LostRangeTuning, soft_maximum, tune_lost_range
from hybrid_collision.approximators.network import mlp_forward
from hybrid_collision.training.tangent_penalty import surface_tangents
from hybrid_collision.training.pipeline import _box_periodic, calibrate_on_dataset, grid_metrics
from hybrid_collision.jointspace.dataset import load_dataset
from hybrid_collision.jointspace.grid import grid_points
from hybrid_collision.learning import dataset_oracle
from hybrid_collision_repro.table1 import _slug


def base_fit(ds, hidden: tuple[int, ...], seed: int, max_iter: int, max_samples: int, cache: Path) -> MLPApproximator:
    """The untuned fit (the library's recipe with ``tune_iter=0``), cached as an approximator file."""
    if cache.exists():
        return load_approximator(cache, MLPApproximator)
    box, periodic = _box_periodic(ds)
    approx = MLPApproximator(hidden, box=box, periodic=periodic, seed=seed, tune_iter=0, max_iter=max_iter,
                             max_samples=max_samples)
    t = time.perf_counter()
    approx.fit(ds.q, ds.d)
    print(json.dumps({"base_fit_s": round(time.perf_counter() - t, 1)}), flush=True)
    cache.parent.mkdir(parents=True, exist_ok=True)
    approx.save(cache)
    return approx


def parse_variant(spec: str) -> dict:
    """One variant from its JSON text; an unknown key or bad JSON names the valid ones."""
    fields = set(LostRangeTuning.__dataclass_fields__)
    try:
        variant = json.loads(spec)
    except json.JSONDecodeError as exc:
        raise SystemExit(f"variant {spec!r} is not JSON ({exc}); write e.g. '{{\"temperature\": 0.0005}}'") from None
    if not isinstance(variant, dict):
        raise SystemExit(f"variant {spec!r} must be a JSON object of {sorted(fields)}, label, stages")
    stages = variant.get("stages", [{}])
    if not isinstance(stages, list) or not stages or not all(isinstance(stage, dict) for stage in stages):
        raise SystemExit(f"variant {spec!r}: \"stages\" must be a non-empty list of JSON objects (one per L-BFGS run), "
                         f"got {stages!r}")
    for part in [variant, *stages]:
        unknown = set(part) - fields - {"label", "stages"}
        if unknown:
            raise SystemExit(f"variant {spec!r}: unknown key(s) {sorted(unknown)}; valid: {sorted(fields)}, label, stages")
        LostRangeTuning(**{k: v for k, v in {**variant, **part}.items() if k in fields})  # bad values: InputError
    return variant


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("variants", nargs="+", help="JSON objects of LostRangeTuning fields (+ label, stages)")
    ap.add_argument("--hidden", default="8", help="hidden widths, e.g. 20 or 48,18")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-iter", type=int, default=3000, help="iterations of the base fit")
    ap.add_argument("--max-samples", type=int, default=50_000, help="MLPApproximator max_samples (table1 full 3-D: 150000)")
    ap.add_argument("--cache-dir", default="out/tuning_sweep")
    ap.add_argument("--threads", type=int, default=1, help="threads of the tuning's passes (same result for any number)")
    ap.add_argument("--plain", action="store_true",
                    help="screen: the plain shift instead of the search calibration (fast, not conservative)")
    ap.add_argument("--heldout", metavar="DATASET",
                    help="screen: the plain shift raised to the max over this other sampling's surface (no search)")
    ap.add_argument("--save-dir", metavar="DIR", help="write each variant's tuned, calibrated model to DIR/<label>.npz")
    ap.add_argument("--tune-on-grid", type=int, metavar="MAX_ROWS",
                    help="bound: tune on the dataset's grid (the test set, saturated rows subsampled to MAX_ROWS) "
                         "instead of its samples")
    args = ap.parse_args()
    if args.tune_on_grid is not None and args.tune_on_grid < 1:
        raise SystemExit(f"--tune-on-grid needs a row count ≥ 1 (e.g. 300000), got {args.tune_on_grid}")
    variants = [parse_variant(spec) for spec in args.variants]
    file_names = [_slug(str(v.get("label", spec))) for spec, v in zip(args.variants, variants)]
    if args.save_dir is not None and len(set(file_names)) < len(file_names):
        raise SystemExit(f"--save-dir needs a distinct label per variant (file names {file_names}); add \"label\" to each")

    ds = load_dataset(args.dataset)
    if ds.grid is None:
        raise SystemExit(f"{args.dataset} has no grid; sample it with --grid")
    hidden = tuple(int(h) for h in args.hidden.split(","))
    cache = Path(args.cache_dir) / f"{Path(args.dataset).stem}_{args.hidden}_s{args.seed}_it{args.max_iter}_n{args.max_samples}.npz"
    base = base_fit(ds, hidden, args.seed, args.max_iter, args.max_samples, cache)
    screen = args.plain or args.heldout is not None
    oracle = None if screen else dataset_oracle(ds)  # the screens need no collision checks
    calibration = {"search": False, "margin": "none"} if screen else None
    heldout = None
    if args.heldout is not None:
        other = load_dataset(args.heldout)
        if other.meta.get("pair") != ds.meta.get("pair") or other.meta.get("joints") != ds.meta.get("joints"):
            raise SystemExit(f"--heldout {args.heldout} samples {other.meta.get('pair')} over "
                             f"{other.meta.get('joints')}, not {ds.meta.get('pair')} over {ds.meta.get('joints')}; "
                             "give a sampling of the same pair")
        heldout = np.vstack([other.surface, other.surface_inside])
    grid_q, free = grid_points(ds.grid.axes), ~np.asarray(ds.grid.in_collision, dtype=bool).ravel()
    if args.tune_on_grid is None:
        x, target, d, weights = base.training_set(ds.q, ds.d)  # the rows MLPApproximator.fit tunes on
    else:
        grid_fit = copy.deepcopy(base)
        grid_fit.max_samples = args.tune_on_grid
        x, target, d, weights = grid_fit.training_set(grid_q, np.asarray(ds.grid.d, dtype=np.float64).ravel())
    tangents = surface_tangents(base.features_, ds.surface, ds.surface_normal)  # for tangent_weight > 0

    for spec, variant, file_name in zip(args.variants, variants, file_names):
        label = variant.pop("label", spec)
        stages = variant.pop("stages", [{}])
        approx = copy.deepcopy(base)
        t = time.perf_counter()
        settings = [LostRangeTuning(**{**variant, **stage}) for stage in stages]
        with threadpool_limits(1), tqdm(total=sum(s.iterations for s in settings), desc=f"tuning {label}",
                                        file=sys.stderr, mininterval=30) as bar:
            w, b, n_iter = tune_lost_range(approx.weights_, approx.biases_, x, target, d, weights, settings,
                                          callback=lambda: bar.update(1), tangents=tangents, threads=args.threads)
        approx.weights_, approx.biases_ = w, b
        tune_s = time.perf_counter() - t
        tau = soft_maximum(mlp_forward(x[d <= 0.0], w, b)[0], settings[-1].temperature)
        t = time.perf_counter()
        cal, _ = calibrate_on_dataset(approx, ds, oracle=oracle, seed=args.seed, calibration=calibration)
        if heldout is not None:
            approx.offset = max(cal.offset, float(approx.predict_raw(heldout).max()))
        m = grid_metrics(approx, ds.grid)
        raw = approx.predict_raw(grid_q)
        grid_shift = float(raw[~free].max())
        print(json.dumps({
            "label": label, "lost_range_pct": round(m.lost_range_pct, 4), "false_negatives": m.false_negatives,
            "lost_at_zero_pct": round(100 * float(np.mean(raw[free] <= 0.0)), 4),
            "lost_at_grid_shift_pct": round(100 * float(np.mean(raw[free] <= grid_shift)), 4),
            "grid_shift": round(grid_shift, 5),
            "offset": round(approx.offset, 4), "plain_shift": round(cal.base_offset, 4), "tau": round(tau, 4),
            "rmse_near": round(m.rmse_near, 4), "tune_iterations": n_iter, "tune_s": round(tune_s, 1),
            "calibration_s": round(time.perf_counter() - t, 1),
        }), flush=True)
        if args.save_dir is not None:
            path = Path(args.save_dir) / f"{file_name}.npz"
            path.parent.mkdir(parents=True, exist_ok=True)
            approx.save(path)


if __name__ == "__main__":
    main()
