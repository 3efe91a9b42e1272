"""Quality probe of the MLP training recipes: lost range of motion at zero false negatives.

Problems:

* ``--problem solo-like`` (default): the exact signed distance of ``tests/synthetic.py``'s ``solo_like_2d()``
  (Solo12's FL shoulder free-region boundary, traced with coal, as polylines), sampled like the
  pipeline does (uniform random points + bisection between free/colliding pairs). Exact surface
  points give the offset the continuum really needs (``sup``) and false negatives on S itself.
* ``--dataset ds.npz``: a joint-space dataset written by ``hybrid_collision.jointspace`` (with a
  grid): the real robot. Truth on the grid = the oracle's labels and the dataset's dS.

For each recipe: fit, calibrate on colliding random points + colliding bracket ends + surface
samples — plain shift (none), tangent bound, search with the exact oracle — then count false
negatives (grid / exact surface) and the lost range on the grid.

    .venv/bin/python benchmarks/approximator_probe.py --hidden 8 --recipes plain,w,clipw,refine
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hybrid_collision.approximators import MLPApproximator
from hybrid_collision.training import calibrate_offset

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # the known-answer problems live with the tests
import synthetic as syn  # noqa: E402

MARGINS = ("none", "tangent", "search")

RECIPES = {
    "default": {"library_defaults": True},  # MLPApproximator's defaults (clip + weights + lost-range tuning)
    "untuned": {"library_defaults": True, "tune_iter": 0},  # the same without the tuning
    "default-restarts": {"library_defaults": True, "n_restarts": 4},
    "plain": {},
    "w": {"weights": 0.05},
    "w02": {"weights": 0.02},
    "clip": {"clip": (-0.3, 0.3)},
    "clipw": {"clip": (-0.3, 0.3), "weights": 0.05},
    "clipw-10k": {"clip": (-0.3, 0.3), "weights": 0.05, "max_iter": 10000},
    "clipw-restarts": {"clip": (-0.3, 0.3), "weights": 0.05, "n_restarts": 4},
    "clipw-ghost": {"clip": (-0.3, 0.3), "weights": 0.05, "ghost": 0.03},
    "clipw-brackets": {"clip": (-0.3, 0.3), "weights": 0.05, "brackets": True},
    "refine": {"clip": (-0.3, 0.3), "weights": 0.05, "refine_rounds": 10},
    "refine20": {"clip": (-0.3, 0.3), "weights": 0.05, "refine_rounds": 20},
    "refine-restarts": {"clip": (-0.3, 0.3), "weights": 0.05, "refine_rounds": 10, "n_restarts": 4},
    "refine-noclip": {"weights": 0.05, "refine_rounds": 10},
    "refine-clip5": {"clip": (-0.3, 0.5), "weights": 0.05, "refine_rounds": 10},
    "refine-f15": {"weights": 0.05, "refine_rounds": 10, "refine_factor": 1.5},
    "refine-m02": {"weights": 0.05, "refine_rounds": 10, "refine_margin": 0.02},
    "refine-m005": {"weights": 0.05, "refine_rounds": 10, "refine_margin": 0.005},
    "refine-plain": {"refine_rounds": 10},
    "add": {"weights": 0.05, "refine_rounds": 10, "refine_mode": "additive", "refine_factor": 3.0},
    "add20": {"weights": 0.05, "refine_rounds": 20, "refine_mode": "additive", "refine_factor": 3.0},
    "add-clip": {"clip": (-0.3, 0.3), "weights": 0.05, "refine_rounds": 10, "refine_mode": "additive",
                 "refine_factor": 3.0},
    "add-f2": {"weights": 0.05, "refine_rounds": 20, "refine_mode": "additive", "refine_factor": 2.0},
    "add-f5": {"weights": 0.05, "refine_rounds": 20, "refine_mode": "additive", "refine_factor": 5.0},
    "add-f5-40": {"weights": 0.05, "refine_rounds": 40, "refine_mode": "additive", "refine_factor": 5.0},
    "add-m02": {"weights": 0.05, "refine_rounds": 20, "refine_mode": "additive", "refine_factor": 3.0,
                "refine_margin": 0.02},
    "add-m005": {"weights": 0.05, "refine_rounds": 20, "refine_mode": "additive", "refine_factor": 3.0,
                 "refine_margin": 0.005},
    "add-restarts": {"weights": 0.05, "refine_rounds": 20, "refine_mode": "additive", "refine_factor": 3.0,
                     "n_restarts": 4},
    "add-clip5": {"clip": (-0.3, 0.5), "weights": 0.05, "refine_rounds": 20, "refine_mode": "additive",
                  "refine_factor": 3.0},
    "add-clip5-restarts": {"clip": (-0.3, 0.5), "weights": 0.05, "refine_rounds": 20, "refine_mode": "additive",
                           "refine_factor": 3.0, "n_restarts": 4},
    "add-clip5-40": {"clip": (-0.3, 0.5), "weights": 0.05, "refine_rounds": 40, "refine_mode": "additive",
                     "refine_factor": 3.0},
    "add-clip5-w02": {"clip": (-0.3, 0.5), "weights": 0.02, "refine_rounds": 20, "refine_mode": "additive",
                      "refine_factor": 3.0},
    "add-10k": {"weights": 0.05, "refine_rounds": 20, "refine_mode": "additive", "refine_factor": 3.0,
                "max_iter": 10000},
    "add-clip5-10k": {"clip": (-0.3, 0.5), "weights": 0.05, "refine_rounds": 20, "refine_mode": "additive",
                      "refine_factor": 3.0, "max_iter": 10000},
    "clip1w": {"clip": (-0.1, 0.3), "weights": 0.05},
    "clip1w-refine": {"clip": (-0.1, 0.3), "weights": 0.05, "refine_rounds": 10},
    "clip1w-add": {"clip": (-0.1, 0.3), "weights": 0.05, "refine_rounds": 10, "refine_mode": "additive",
                   "refine_factor": 3.0},
}
MLP_KEYS = ("clip", "max_iter", "n_restarts", "refine_rounds", "refine_factor", "refine_margin", "refine_mode",
            "refine_iter", "tune_iter", "tune_weight", "tune_softness", "tune_temperature", "tune_band")


@dataclass
class Problem:
    name: str
    q: np.ndarray  # training configurations (random + surface)
    d: np.ndarray
    colliding: np.ndarray  # colliding random points + colliding bracket ends
    colliding_d: np.ndarray  # their dS
    surface: np.ndarray
    surface_normal: np.ndarray
    inside: np.ndarray
    outside: np.ndarray
    grid_q: np.ndarray
    grid_d: np.ndarray
    grid_coll: np.ndarray
    exact_surface: np.ndarray | None  # points exactly on S (known-answer problems only)
    tolerance: float
    oracle: object  # exact collision check q (N, k) -> bool (N,)


def synthetic_problem(n_random, n_surface, tolerance, grid, seed, labels="exact") -> Problem:
    field = syn.solo_like_2d()
    ds = syn.sample_dataset(field, n_random, n_surface, tolerance, seed=seed)
    if labels == "sampled":  # dS as the pipeline computes it: distance to the nearest surface *sample*
        from scipy.spatial import cKDTree

        tree = cKDTree(np.mod(ds.surface + np.pi, 2 * np.pi), boxsize=2 * np.pi)
        dist = tree.query(np.mod(ds.q + np.pi, 2 * np.pi))[0]
        ds.d = np.where(ds.in_collision, -dist, dist)
        ds.d[ds.n_random:] = 0.0
    grid_q = syn.grid(grid, 2)
    grid_d = field.distance(grid_q)
    return Problem(field.name, ds.q, ds.d, ds.colliding, field.distance(ds.colliding), ds.surface, ds.surface_normal, ds.inside, ds.outside,
                   grid_q, grid_d, grid_d < 0, field.boundary_points(2e-4), tolerance, field.in_collision)


def dataset_problem(path, leg: str, dims: int) -> Problem:
    import hybrid_collision as hc
    from hybrid_collision.jointspace.dataset import load_dataset
    from hybrid_collision.jointspace.oracle import CollisionOracle
    from hybrid_collision.jointspace.presets import solo12_shoulder

    ds = load_dataset(path)
    if ds.grid is None:
        raise SystemExit(f"{path} has no grid; sample it with grid=...")
    n = ds.n_random
    coll = ds.in_collision[:n]
    colliding = np.vstack([ds.q[:n][coll], ds.surface_inside])
    inside_d = ds.surface_distance().signed(ds.surface_inside, np.ones(len(ds.surface_inside), bool)).d
    colliding_d = np.concatenate([ds.d[:n][coll], inside_d])
    return Problem(ds.meta.get("pair", str(path)), ds.q, ds.d, colliding, colliding_d, ds.surface, ds.surface_normal,
                   ds.surface_inside, ds.surface_outside, ds.grid.q, ds.grid.d.ravel(), ds.grid.in_collision.ravel(),
                   None, float(ds.meta["tolerance"]),
                   CollisionOracle(solo12_shoulder(hc.load_robot("solo12"), leg, dims)).in_collision)


def run(prob: Problem, hidden, name, recipe, seed) -> dict:
    q, d = prob.q, prob.d
    extra_q, extra_d = [], []
    if recipe.get("brackets"):
        half = prob.tolerance / 2
        extra_q += [prob.inside, prob.outside]
        extra_d += [np.full(len(prob.inside), -half), np.full(len(prob.outside), half)]
    if recipe.get("ghost"):
        eps = recipe["ghost"]  # first-order dS off the surface along its normal (Sobolev-like)
        extra_q += [prob.surface + eps * prob.surface_normal, prob.surface - eps * prob.surface_normal]
        extra_d += [np.full(len(prob.surface), eps), np.full(len(prob.surface), -eps)]
    if extra_q:
        q = np.vstack([q, *extra_q])
        d = np.concatenate([d, *extra_d])
    if recipe.get("library_defaults"):
        params = {k: v for k, v in recipe.items() if k in MLP_KEYS}
    else:  # recipes are written relative to the paper's plain squared-error fit
        params = {"clip": None, "surface_weight": None, "refine_rounds": 0, "tune_iter": 0, "max_iter": 3000,
                  "refine_mode": "multiplicative", "refine_factor": 2.0, "refine_iter": 1000}
        params.update({k: v for k, v in recipe.items() if k in MLP_KEYS})
        if "weights" in recipe:
            params["surface_weight"] = recipe["weights"]
    w = None
    t0 = time.perf_counter()
    approx = MLPApproximator(hidden, seed=seed, **params).fit(q, d, sample_weight=w)
    seconds = time.perf_counter() - t0
    coll = prob.grid_coll
    raw_grid = approx.predict_raw(prob.grid_q)
    near = np.abs(prob.grid_d) <= 0.3
    sup = float(raw_grid[coll].max())
    if prob.exact_surface is not None:
        raw_exact = approx.predict_raw(prob.exact_surface)
        sup = max(sup, float(raw_exact.max()))
    row = {"recipe": name, "architecture": approx.architecture, "seconds": round(seconds, 1),
           "iterations": approx.n_iter_, "sup": sup, "restart_scores": approx.restart_scores_,
           "rmse_near": float(np.sqrt(np.mean((raw_grid - prob.grid_d)[near] ** 2)))}
    for margin in MARGINS:
        kind = {"search": "tangent"}.get(margin, margin)
        cal = calibrate_offset(approx, prob.colliding, d_collide=prob.colliding_d, surface=prob.surface,
                               surface_tolerance=prob.tolerance, margin=kind,
                               oracle=prob.oracle if margin == "search" else None, seed=seed)
        pred = raw_grid - cal.offset
        row[f"offset_{margin}"] = cal.offset
        row[f"fn_{margin}"] = int(np.count_nonzero(coll & (pred > 0)))
        row[f"fn_exact_{margin}"] = (
            int(np.count_nonzero(raw_exact - cal.offset > 0)) if prob.exact_surface is not None else -1
        )
        row[f"lost_{margin}"] = 100.0 * float(np.mean(pred[~coll] <= 0))
        row[f"calls_{margin}"] = cal.oracle_calls
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hidden", default="8", help="hidden widths, comma separated (8 | 20 | 48,18)")
    ap.add_argument("--recipes", default="plain,w,clipw,refine")
    ap.add_argument("--dataset", help="a jointspace dataset .npz with a grid (default: the synthetic problem)")
    ap.add_argument("--leg", default="FL", help="Solo12 leg of the dataset (for the collision oracle)")
    ap.add_argument("--dims", type=int, default=2, help="2 (HAA, HFE) or 3 (+ KFE)")
    ap.add_argument("--n-random", type=int, default=20000)
    ap.add_argument("--n-surface", type=int, default=4000)
    ap.add_argument("--tolerance", type=float, default=1e-3)
    ap.add_argument("--grid", type=int, default=400)
    ap.add_argument("--labels", choices=("exact", "sampled"), default="exact",
                    help="synthetic training labels: exact dS, or distance to the nearest surface sample")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    hidden = tuple(int(h) for h in args.hidden.split(","))
    if args.dataset:
        prob = dataset_problem(args.dataset, args.leg, args.dims)
    else:
        prob = synthetic_problem(args.n_random, args.n_surface, args.tolerance, args.grid, args.seed, args.labels)
    rows = []
    for name in args.recipes.split(","):
        row = run(prob, hidden, name, RECIPES[name], args.seed)
        rows.append(row)
        if not args.json:
            print(
                f"{row['recipe']:15s} {row['architecture']:9s} {row['seconds']:6.1f}s it={row['iterations']:5d} "
                f"rmse(|d|<.3)={row['rmse_near']:.4f} sup={row['sup']:.4f} | "
                + " | ".join(
                    f"{m}: off={row['offset_' + m]:.4f} FN={row['fn_' + m]}/{row['fn_exact_' + m]} "
                    f"lost={row['lost_' + m]:.2f}%"
                    for m in MARGINS
                ),
                flush=True,
            )
    if args.json:
        print(json.dumps({"problem": prob.name, "grid_points": int(len(prob.grid_q)), "rows": rows}))


if __name__ == "__main__":
    main()
