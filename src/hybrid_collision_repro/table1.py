"""The paper's Table I, reproduced (§III-C, §V-A).

Every row is one run of THE pipeline, :func:`hybrid_collision.learning.train_pair` (dataset → fit →
conservative calibration → metrics on the dataset's held-out grid); one dataset is sampled per
pair and shared by all its rows:

* Solo12 FL shoulder 2-D (HAA, HFE): SVR with ~313 and ~47 support vectors, Fourier series with
  112 / 47 / 26 coefficients, MLP [4,8,1] and [4,20,1];
* Solo12 FL shoulder 3-D (HAA, HFE, KFE), upper + lower leg: MLP [6,18,1] and [6,48,18,1];
* Talos left shoulder (arm_left_1..3 within the joint limits, vs the torso): MLP [3,18,1] (a
  bounded joint enters scaled, one feature each; the paper shows this pair in Fig. 7 only).

:func:`run_table1` writes ``table1.md`` (ours beside the paper's figures), ``table1.json``, the
Fig. 5 / Fig. 6 panels (:func:`~hybrid_collision_repro.figures.figure_panels`) and every trained
approximator (``approximators/*.npz``).
"""

from __future__ import annotations

import dataclasses
import json
import os
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hybrid_collision.training.recipes import apply_recipe
from hybrid_collision.errors import ConfigError, HybridCollisionError
from hybrid_collision.files import atomic_write_text, json_safe
from hybrid_collision.logs import ProgressArg, report
from hybrid_collision.learning import resolve_options
from hybrid_collision.validation import positive_int

__all__ = ["PAIRS", "ROWS", "FULL_SIZES", "QUICK_SIZES", "PairSpec", "RowSpec", "Sizes", "run_table1",
           "select_pairs", "table1_markdown"]

FORMAT = "hybrid-collision/table1"
FORMAT_VERSION = 1


# ---------------------------------------------------------------------------------------------
# what the table holds


@dataclass(frozen=True)
class Sizes:
    """Dataset sizes of one pair: uniform random points, surface points, test-grid resolution."""

    n_random: int
    n_surface: int
    grid: int


@dataclass(frozen=True)
class PairSpec:
    """A close pair of the table: built-in config name and joint-space pair name."""

    key: str
    config: str
    pair: str
    label: str


@dataclass(frozen=True)
class RowSpec:
    """One row: method, the paper's label of its size, approximator options (the SVR rows give
    ``n_support``: the approximator searches its ε for that many support vectors).
    ``figure``: the paper figure drawn for this row (Fig. 5 / 6).
    """

    pair: str
    method: str
    label: str
    options: dict = field(default_factory=dict)
    figure: str | None = None
    quick_options: dict = field(default_factory=dict)  # overrides of ``options`` in ``--quick`` (a shorter budget)
    full_options: dict = field(default_factory=dict)  # overrides in the full run, after the pair's FULL_OPTIONS


PAIRS: dict[str, PairSpec] = {
    p.key: p
    for p in (
        PairSpec("solo12_2d", "solo12_paper", "base_link:FL_UPPER_LEG", "Solo12 FL shoulder 2-D (HAA, HFE)"),
        PairSpec("solo12_3d", "solo12_3d", "base_link:FL_UPPER_LEG+FL_LOWER_LEG",
                 "Solo12 FL shoulder 3-D (HAA, HFE, KFE)"),
        PairSpec("talos", "talos", "torso_2_link:arm_left_2_link+arm_left_3_link",
                 "Talos left shoulder 3-D (arm_left_1..3, joint limits)"),
    )
}

# The rows' recipes are the package's named ones (hybrid_collision/training/recipes.toml, with why each);
# what each was measured to give is in benchmarks/approximator_probe.md.
NOTCH_TUNING = apply_recipe("mlp", {"recipe": "notch"})  # [4,20,1]
WIDE_BAND = apply_recipe("mlp", {"recipe": "wide-band"})  # 3-D Solo12
LONG_NOTCH_TUNING = apply_recipe("mlp", {"recipe": "long-notch"})  # 3-D [6,18,1], full run only
TANGENT_TUNING = apply_recipe("mlp", {"recipe": "tangent"})  # 3-D [6,48,18,1], full run only
RESTARTED_TUNING = apply_recipe("mlp", {"recipe": "restarted"})  # 2-D [4,8,1], full run only

ROWS: tuple[RowSpec, ...] = (
    RowSpec("solo12_2d", "svr", "313 SV", {"n_train": 2000, "n_support": 313}, figure="fig6"),
    RowSpec("solo12_2d", "svr", "47 SV", {"n_train": 2000, "n_support": 47}),
    RowSpec("solo12_2d", "fourier", "112 coeffs", {"n_coefficients": 112}),
    RowSpec("solo12_2d", "fourier", "47 coeffs", {"n_coefficients": 47}),
    RowSpec("solo12_2d", "fourier", "26 coeffs", {"n_coefficients": 26}),
    RowSpec("solo12_2d", "mlp", "[4,8,1]", {"hidden": [8]}, figure="fig5", full_options=RESTARTED_TUNING),
    RowSpec("solo12_2d", "mlp", "[4,20,1]", {"hidden": [20], **NOTCH_TUNING}, quick_options={"tune_iter": 1500}),
    RowSpec("solo12_3d", "mlp", "[6,18,1]", {"hidden": [18], **WIDE_BAND}, full_options=LONG_NOTCH_TUNING),
    RowSpec("solo12_3d", "mlp", "[6,48,18,1]", {"hidden": [48, 18], **WIDE_BAND}, full_options=TANGENT_TUNING),
    RowSpec("talos", "mlp", "[3,18,1]", {"hidden": [18]}),
)

#: The paper's sizes (Talos: the built-in config's).
FULL_SIZES: dict[str, Sizes] = {
    "solo12_2d": Sizes(100_000, 5_000, 200),
    "solo12_3d": Sizes(1_000_000, 100_000, 100),
    "talos": Sizes(100_000, 20_000, 60),
}

#: ``--quick``: small enough for ≤ 5 minutes on 2 cores, sampling included.
QUICK_SIZES: dict[str, Sizes] = {
    "solo12_2d": Sizes(20_000, 4_000, 200),
    "solo12_3d": Sizes(30_000, 6_000, 50),
    "talos": Sizes(20_000, 5_000, 40),
}

#: ``--quick``: shorter MLP training (per pair, merged over the row options), so the whole run stays within a few
#: minutes on 2 cores.
QUICK_OPTIONS: dict[str, dict[str, dict]] = {
    "solo12_2d": {"mlp": {"max_iter": 1500, "tune_iter": 1000}},
    "solo12_3d": {"mlp": {"max_iter": 200, "tune_iter": 200}},
    "talos": {"mlp": {"max_iter": 500, "tune_iter": 500}},
}

#: Full mode: the 3-D Solo12 rows train 2000 L-BFGS iterations on at most 150 000 samples (every near-surface
#: sample is kept), then tune as their rows say (``LONG_NOTCH_TUNING`` / ``TANGENT_TUNING``).
FULL_OPTIONS: dict[str, dict[str, dict]] = {
    "solo12_3d": {"mlp": {"max_iter": 2000, "tune_iter": 1500, "max_samples": 150_000}},
}

#: ``--quick``: rows (``pair`` or ``pair:method``) whose offset is found by the calibration search
#: with the exact oracle; the others get the oracle-free tangent bound. The search costs ~10⁵
#: collision checks on the 2-D surface and ~10⁶ on a 3-D one.
QUICK_SEARCH = ("solo12_2d:mlp",)

#: Relative cost of a row, for scheduling the longest first.
_COST = {"svr": 1.0, "fourier": 0.5, "mlp": 3.0}

def _slug(text: str) -> str:
    keep = "".join(c if c.isalnum() else "-" for c in text.lower())
    return "-".join(p for p in keep.split("-") if p)


# ---------------------------------------------------------------------------------------------
# one approximator through the pipeline


def _rmse_target(approx, d: np.ndarray, raw: np.ndarray) -> float:
    """RMSE against what the approximator was trained on (``target(d)``: dS saturated by its
    ``clip``), the fair measure of fit quality for a clipped target."""
    target = approx.target(d) if hasattr(approx, "target") else d
    return float(np.sqrt(np.mean((raw - target) ** 2)))


def _fit_row(dataset, spec: RowSpec, options: dict, seed: int, oracle) -> tuple[dict, object]:
    """Run the pipeline for one row → (row without timings, fitted approximator). Picklable."""
    from hybrid_collision.learning import train_pair

    t0 = time.perf_counter()
    opts = resolve_options(spec.method, options)
    result = train_pair(dataset, spec.method, opts, seed=seed, oracle=oracle, timing=False)
    seconds = time.perf_counter() - t0
    approx, m, cal = result.approximator, result.metrics, result.calibration
    grid = dataset.grid
    raw = approx.predict_raw(grid.q)
    row = {
        "method": spec.method,
        "label": spec.label,
        "architecture": approx.architecture,
        "n_params": int(approx.n_params),
        "n_flops": int(approx.n_flops),
        "rmse": m.rmse,
        "rmse_near": m.rmse_near,
        "rmse_target": _rmse_target(approx, grid.d.reshape(-1), raw),
        "false_negatives": int(m.false_negatives),
        "false_negatives_test": int(m.false_negatives_test),
        "false_positives": int(m.false_positives),
        "n_grid_free": int(m.n_grid_free),
        "n_grid_colliding": int(m.n_grid_colliding),
        "lost_range_pct": float(m.lost_range_pct),
        "offset": float(cal.offset),
        "base_offset": float(cal.base_offset),
        "calibration": cal.margin_kind,
        "oracle_calls": int(cal.oracle_calls),
        "options": {k: v for k, v in opts.items() if k not in ("box", "periodic", "progress")},
        "seconds": seconds,
    }
    if spec.method == "svr":
        row["n_support"] = int(approx.n_support_)
        row["epsilon"] = float(approx.epsilon_)
    return row, approx


def _fit_task(dataset, spec: RowSpec, options: dict, seed: int, pair_cfg, search: bool):
    """Worker entry: ``pair_cfg`` = (config name, JointSpacePairConfig); with ``search`` the
    pair's exact oracle is built in this process for the calibration search."""
    oracle = None
    if search:
        from hybrid_collision.learning import pair_oracle

        oracle = pair_oracle(_robot(pair_cfg[0]), pair_cfg[1])
    return _fit_row(dataset, spec, options, seed, oracle)


_ROBOTS: dict = {}


def _robot(config_name: str):
    if config_name not in _ROBOTS:
        import hybrid_collision as hc

        _ROBOTS[config_name] = hc.load_config(config_name).robot.load()
    return _ROBOTS[config_name]


# ---------------------------------------------------------------------------------------------
# timings (serial, in the calling process, after all fits)


def c_time_approximator(approx, work_dir, *, seconds: float = 0.05, repeats: int = 5) -> float:
    """µs per call of the generated C code (d and ∂d/∂q, gcc -O3) of one approximator, timed
    from a C harness (:func:`hybrid_collision.codegen.timing.time_c`)."""
    import casadi

    from hybrid_collision.codegen.emit import emit_c
    from hybrid_collision.codegen.timing import time_c

    k = approx.n_dims
    q = casadi.SX.sym("q", k)
    f = casadi.Function("distances", [q], [approx.to_casadi(q), approx.gradient_to_casadi(q).T])
    code = emit_c("approximator", {"distances": f}, ["pair"], k, work_dir)
    box = np.asarray(approx.box if approx.box is not None else [[-np.pi, np.pi]] * k, dtype=np.float64)
    rng = np.random.default_rng(0)
    samples = [rng.uniform(box[:, 0], box[:, 1], (64, k))]
    return float(time_c(code, "distances", samples=samples, seconds=seconds, repeats=repeats).us_per_call)


def _time_row(row: dict, approx, q_one: np.ndarray, c_timing: bool) -> None:
    from hybrid_collision.approximators.metrics import time_per_call

    row["us_per_call"] = time_per_call(approx.predict, q_one)
    row["us_per_call_gradient"] = time_per_call(approx.gradient, q_one)
    row["c_us_per_call"] = float("nan")
    if c_timing:
        try:
            with tempfile.TemporaryDirectory(prefix="hc_table1_") as tmp:
                row["c_us_per_call"] = c_time_approximator(approx, tmp)
        except (HybridCollisionError, OSError) as exc:  # no compiler, …: the row stays valid without a C time
            row["c_timing_error"] = f"{type(exc).__name__}: {exc}"


# ---------------------------------------------------------------------------------------------
# the whole table


def _sizes(quick: bool, sizes: dict | None) -> dict[str, Sizes]:
    out = dict(QUICK_SIZES if quick else FULL_SIZES)
    for key, value in (sizes or {}).items():
        if key not in PAIRS:
            raise ConfigError(f"sizes has an unknown pair {key!r}; known: {sorted(PAIRS)}")
        out[key] = value if isinstance(value, Sizes) else Sizes(*(int(v) for v in value))
    return out


def _row_options(spec: RowSpec, quick: bool, options: dict | None) -> dict:
    opts = dict(spec.options)
    opts.update((QUICK_OPTIONS if quick else FULL_OPTIONS).get(spec.pair, {}).get(spec.method, {}))
    opts.update(spec.quick_options if quick else spec.full_options)
    opts.update((options or {}).get(spec.method, {}))
    return opts


def select_pairs(pairs=None) -> tuple[str, ...]:
    """Pair keys of :data:`PAIRS` in table order, from ``None`` (all), a list of keys or a
    comma-separated string (``"solo12_2d,talos"``); an unknown key is a ConfigError listing the
    valid ones."""
    if pairs is None:
        return tuple(PAIRS)
    if isinstance(pairs, str):
        pairs = pairs.split(",")
    wanted = [str(p).strip() for p in pairs]
    unknown = [p for p in wanted if p not in PAIRS]
    if unknown or not wanted:
        what = f"unknown pair(s) {', '.join(map(repr, unknown))}" if unknown else "no pair given"
        raise ConfigError(f"table1: {what}; valid pairs: {', '.join(PAIRS)}")
    return tuple(k for k in PAIRS if k in wanted)


def _search_rows(search, quick: bool) -> tuple[str, ...]:
    """The rows calibrated by the oracle search, as pair keys or ``pair:method`` strings."""
    if search is None:
        return QUICK_SEARCH if quick else tuple(PAIRS)
    if isinstance(search, bool):
        return tuple(PAIRS) if search else ()
    if isinstance(search, str):
        search = search.split(",")
    out = tuple(str(x).strip() for x in search)
    methods = {r.method for r in ROWS}
    bad = [x for x in out if x.split(":")[0] not in PAIRS or (":" in x and x.split(":", 1)[1] not in methods)]
    if bad:
        raise ConfigError(f"table1: search names unknown row(s) {', '.join(map(repr, bad))}; give pair keys "
                          f"({', '.join(PAIRS)}) or 'pair:method' (methods {', '.join(sorted(methods))})")
    return out


def _paper(spec: RowSpec, dims: int) -> dict:
    if spec.pair == "talos":  # the paper reports this pair in Fig. 7 only
        return {}
    from hybrid_collision_repro.paper import paper_row

    return paper_row(spec.method, spec.label, dims) or {}


def run_table1(
    quick: bool = False,
    out_dir=None,
    seed: int = 0,
    jobs: int = 2,
    progress: ProgressArg = None,
    *,
    scheduler: str | None = None,
    sizes: dict | None = None,
    options: dict | None = None,
    search: bool | tuple | None = None,
    c_timing: bool = True,
    figures: bool = True,
    pairs=None,
) -> dict:
    """Regenerate every row of Table I (see module doc) and write the report into ``out_dir``.

    quick: the small sizes (:data:`QUICK_SIZES`, shorter 3-D training) instead of the paper's.
    jobs: processes for sampling (oracle calls) and for training rows side by side.
    scheduler: a Dask scheduler address where the oracle's chunks and the rows run instead (None:
        ``$HYBRID_COLLISION_SCHEDULER``, unset: local; :mod:`hybrid_collision.parallel`).
    sizes: ``{pair key: Sizes or (n_random, n_surface, grid)}`` overriding the mode's sizes.
    options: ``{method: {option: value}}`` merged over every row's approximator options.
    search: calibrate with the exact-oracle search (True), the tangent bound (False, faster: no
        oracle calls), or per row (pair keys or ``"pair:method"`` strings); default: every row in
        full mode, :data:`QUICK_SEARCH` in quick.
    c_timing: time the generated C of each approximator (needs gcc); Python times always.
    pairs: only the rows of these pair keys (a list or ``"solo12_2d,talos"``; default: all of
        :data:`PAIRS`); only their datasets are sampled.
    Returns ``{"rows", "datasets", "seconds", "quick", "markdown", "json", "figures", …}``.
    """
    import hybrid_collision as hc
    from hybrid_collision.learning import sample_pair
    from hybrid_collision.parallel import LOCAL, map_ordered, scheduler_address

    start = time.perf_counter()
    positive_int(jobs, "jobs")
    scheduler = scheduler_address(scheduler)
    pair_sizes = _sizes(quick, sizes)
    pairs = select_pairs(pairs)
    specs = tuple(r for r in ROWS if r.pair in pairs)
    search = _search_rows(search, quick)
    out = Path(out_dir) if out_dir is not None else Path("table1")
    out.mkdir(parents=True, exist_ok=True)
    (out / "approximators").mkdir(exist_ok=True)

    def searched(spec: RowSpec) -> bool:
        return spec.pair in search or f"{spec.pair}:{spec.method}" in search

    bar = None if callable(progress) else progress

    # 1. one dataset per pair
    datasets, pair_cfgs, ds_info = {}, {}, []
    for key in dict.fromkeys(r.pair for r in specs):
        spec, size = PAIRS[key], pair_sizes[key]
        cfg = hc.load_config(spec.config)
        pair_cfg = dataclasses.replace(cfg.joint_space_pair(spec.pair), n_random=size.n_random,
                                       n_surface=size.n_surface, grid=size.grid)
        report(progress, f"table1: sampling {spec.label}: {size.n_random} random + {size.n_surface} surface "
                       f"points, {size.grid}^{len(pair_cfg.joints)} grid")
        t = time.perf_counter()
        ds = sample_pair(_robot(spec.config), pair_cfg, seed=seed, jobs=jobs, progress=bar, scheduler=scheduler or LOCAL)
        seconds = time.perf_counter() - t
        datasets[key], pair_cfgs[key] = ds, (spec.config, pair_cfg)
        ds_info.append(json_safe({
            "pair_key": key, "pair": spec.pair, "label": spec.label, "config": spec.config,
            "dims": len(pair_cfg.joints), "joints": list(pair_cfg.joints),
            "n_random": ds.n_random, "n_surface": ds.n_surface, "grid_shape": list(ds.grid.shape),
            "seconds": seconds, "oracle_calls": ds.meta.get("oracle_calls"),
            "fraction_in_collision": ds.meta.get("fraction_in_collision"),
            "grid_fraction_in_collision": float(ds.grid.in_collision.mean()),
            "coverage": ds.meta.get("coverage"), "seed": seed,
        }))
        report(progress, f"table1: {spec.label} sampled in {seconds:.1f} s")

    # 2. fit every row (rows side by side in `jobs` processes, the longest first)
    order = sorted(range(len(specs)), key=lambda i: -_COST[specs[i].method] * datasets[specs[i].pair].q.shape[0]
                   * (1 + sum(specs[i].options.get("hidden", [0]))))
    tasks = [(specs[i], _row_options(specs[i], quick, options)) for i in order]
    report(progress, f"table1: fitting {len(tasks)} approximators "
                     f"({'on ' + scheduler if scheduler else str(jobs) + ' at a time'})")
    t_fit = time.perf_counter()
    fitted = list(map_ordered(_fit_task, [(datasets[s.pair], s, o, seed, pair_cfgs[s.pair], searched(s))
                                          for s, o in tasks],
                              jobs=min(jobs, len(tasks)), scheduler=scheduler,
                              loky_options={"batch_size": 1, "pre_dispatch": "n_jobs"}))
    fit_seconds = time.perf_counter() - t_fit
    results: list = [None] * len(specs)
    for i, res in zip(order, fitted):
        results[i] = res

    # 3. timings (serial), rows, files
    rows, figure_paths = [], []
    for spec, (row, approx) in zip(specs, results):
        ds = datasets[spec.pair]
        dims = int(ds.q.shape[1])
        _time_row(row, approx, ds.grid.q[:1], c_timing)
        paper = _paper(spec, dims)
        name = f"{spec.pair}_{spec.method}_{_slug(spec.label)}"
        path = out / "approximators" / f"{name}.npz"
        approx.save(path)
        full = {
            "pair": PAIRS[spec.pair].pair, "pair_key": spec.pair, "pair_label": PAIRS[spec.pair].label,
            "dims": dims, **row,
            "paper_lost_range_pct": paper.get("lost_range_pct"), "paper_rmse": paper.get("rmse"),
            "paper_us_per_call": paper.get("us_per_call"), "approximator": str(path.relative_to(out)),
        }
        rows.append(json_safe(full))
        report(progress, f"table1: {spec.pair} {approx.architecture}: lost {row['lost_range_pct']:.2f} % "
                       f"(paper {paper.get('lost_range_pct')}), FN {row['false_negatives']}, {row['seconds']:.1f} s")
        if figures and spec.figure:
            from hybrid_collision_repro.figures import figure_panels

            fig_path = out / f"{spec.figure}_{spec.method}_{_slug(approx.architecture)}.png"
            title = (f"{'Fig. 5' if spec.figure == 'fig5' else 'Fig. 6'} — {PAIRS[spec.pair].label}: "
                     f"{spec.method.upper()} {approx.architecture}")
            figure_panels(approx, ds.grid, fig_path, title, joint_names=tuple(ds.meta["joints"][:2]))
            figure_paths.append(str(fig_path))
            rows[-1]["figure"] = fig_path.name

    result = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "quick": bool(quick),
        "seed": int(seed),
        "jobs": int(jobs),
        "scheduler": scheduler,
        "rows": rows,
        "datasets": ds_info,
        "search": list(search),
        "sizes": {k: dataclasses.asdict(pair_sizes[k]) for k in pairs},
        "custom_sizes": bool(sizes),
        "pairs": list(pairs),
        "fit_seconds": fit_seconds,
        "machine": _machine(),
        "figures": figure_paths,
    }
    result["seconds"] = time.perf_counter() - start
    md_path, json_path = out / "table1.md", out / "table1.json"
    result["markdown"], result["json"] = str(md_path), str(json_path)
    atomic_write_text(md_path, table1_markdown(result))
    atomic_write_text(json_path, json.dumps(json_safe(result), indent=2, allow_nan=False) + "\n")
    report(progress, f"table1: done in {result['seconds']:.1f} s → {md_path}")
    return json_safe(result)


def _machine() -> str:
    try:
        from hybrid_collision.codegen.timing import machine_name

        return machine_name()
    except ImportError:  # pragma: no cover - informative only
        return f"{os.cpu_count()} cores"


# ---------------------------------------------------------------------------------------------
# Markdown


def _fmt(value, digits: int = 3, pct: bool = False) -> str:
    if value is None:
        return "–"
    if isinstance(value, int) and not isinstance(value, bool):
        return str(value)
    return f"{value:.{digits}f}" + (" %" if pct else "")


def _where(result: dict) -> str:
    """Where the rows were fitted: the Dask scheduler's address or the number of local processes."""
    scheduler = result.get("scheduler")
    return f"on the Dask cluster {scheduler}" if scheduler else f"{result['jobs']} processes"


def table1_markdown(result: dict) -> str:
    """The report: our rows beside the paper's figures, dataset sizes, how each number is measured."""
    rows, mode = result["rows"], "quick" if result["quick"] else "full"
    if result.get("custom_sizes"):
        mode += ", custom sizes"
    lines = [
        f"# Table I, reproduced ({mode} run, seed {result['seed']})",
        "",
        f"{result.get('machine', '')}; {result['seconds']:.0f} s in total "
        f"(fitting {result.get('fit_seconds', 0):.0f} s, {_where(result)}).",
        "",
        "| pair | method | ours | paper | params | FN (grid) | lost range | paper lost range "
        "| RMSE near (rad) | RMSE fit target | RMSE all | paper RMSE "
        "| C µs/call | paper µs | Python µs | offset (rad) | calibration | fit s |",
        "| --- | --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: "
        "| ---: | ---: | ---: | ---: | --- | ---: |",
    ]
    for r in rows:
        paper = r["label"] if r["paper_lost_range_pct"] is not None else "–"
        lines.append(
            f"| {r['pair_key']} | {r['method']} | {r['architecture']} | {paper} | {r['n_params']} "
            f"| {r['false_negatives']} | {_fmt(r['lost_range_pct'], 2, True)} "
            f"| {_fmt(r['paper_lost_range_pct'], 3, True)} "
            f"| {_fmt(r['rmse_near'], 4)} | {_fmt(r['rmse_target'], 4)} | {_fmt(r['rmse'], 4)} "
            f"| {_fmt(r['paper_rmse'], 4)} | {_fmt(r.get('c_us_per_call'), 2)} "
            f"| {_fmt(r['paper_us_per_call'], 1)} | {_fmt(r.get('us_per_call'), 1)} | {_fmt(r['offset'], 4)} "
            f"| {r['calibration']} | {_fmt(r['seconds'], 1)} |"
        )
    unsafe = [r for r in rows if r["false_negatives"]]
    if unsafe:
        lines += ["", "**Not conservative on the held-out grid** (false negatives > 0):", ""]
        lines += [f"* {r['pair_key']} {r['method']} {r['architecture']}: {r['false_negatives']} colliding grid nodes "
                  f"predicted free" for r in unsafe]
    lines += ["", "## Datasets (one per pair, shared by its rows)", "",
              "| pair | joints | random | surface | grid | colliding (grid) | sampling s | oracle calls |",
              "| --- | --- | ---: | ---: | --- | ---: | ---: | ---: |"]
    for d in result["datasets"]:
        lines.append(
            f"| {d['label']} | {', '.join(d['joints'])} | {d['n_random']} | {d['n_surface']} "
            f"| {'×'.join(map(str, d['grid_shape']))} | {_fmt(100 * d['grid_fraction_in_collision'], 1, True)} "
            f"| {_fmt(d['seconds'], 1)} | {d['oracle_calls']} |"
        )
    figs = result.get("figures") or []
    lines += [
        "",
        "## How the numbers are measured",
        "",
        "* **Ground truth**: every grid node labelled by the exact mesh collision check (coal); dS (eq. 6) "
        "= signed distance to the nearest sampled surface point. The grid is uniform over the sampled box "
        "and is not used for training (except by the Fourier rows, which are by definition the FFT of dS "
        "on that grid, eq. 8).",
        "* **Calibration** (§V-A): the learned dS is shifted by the offset d_off "
        "(d̃ = d − d_off) so that no colliding configuration of the calibration set — colliding random "
        "points, the colliding end of every surface bisection, the surface samples — is predicted free, "
        "plus a margin: `tangent` = first-order bound between surface samples; `+search` = maximum of the "
        "fit over the collision surface found by a local search with the exact collision check.",
        "* **False negatives (FN)**: grid nodes in collision that the calibrated model predicts free "
        "(d̃ > 0). Must be 0.",
        "* **Lost range of motion**: the free grid nodes the calibrated model predicts in collision "
        "(d̃ ≤ 0), as a share of all free grid nodes — the paper's \"false positives after removing the "
        "false negatives\" on a homogeneous sampling.",
        "* **RMSE** of the raw fit (no offset) on the grid, in rad: *near* = where |dS| ≤ 0.3 rad (the band "
        "the safety controller acts in); *fit target* = against dS saturated the way the model was trained "
        "(the MLP clips its target to [−0.3, 0.5] rad by default, so far from the surface it does not "
        "follow dS); *all* = against dS on the whole grid — the paper's definition for an unclipped fit.",
        "* **Times**: *C* = generated ANSI-C of d and ∂d/∂q (gcc -O3), µs per call timed from a C harness, "
        "median of 5 runs; *Python* = `predict` for one configuration, median after warm-up. The paper's "
        "times are its C++ on its own machine.",
        "* Architecture: ours as fitted — the Fourier count is the real parameters of a conjugate-symmetric "
        "selection (one less than asked when the mean term is kept); SVR support vectors are those of the "
        "ε giving the nearest count to the paper's.",
    ]
    if figs:
        lines += ["", "## Figures", ""] + [f"* `{Path(f).name}`" for f in figs]
    return "\n".join(lines) + "\n"
