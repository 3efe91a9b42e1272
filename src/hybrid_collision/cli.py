"""The ``hybrid-collision`` command line (docs/architecture.md, *Command line and JSON keys*)."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

from hybrid_collision.errors import HybridCollisionError, InputError
from hybrid_collision.files import json_safe
from hybrid_collision.logs import configure as configure_logging, unconfigure as unconfigure_logging


def _print_json(obj) -> None:
    json.dump(json_safe(obj), sys.stdout, indent=2, allow_nan=False)
    sys.stdout.write("\n")


def _table(rows: list[dict], columns: list[tuple[str, str, str]]) -> str:
    """Plain-text table; ``columns`` = (key, header, format)."""
    cells = [[h for _, h, _ in columns]]
    for row in rows:
        cells.append(["" if row.get(k) is None else format(row[k], f) for k, _, f in columns])
    widths = [max(len(r[i]) for r in cells) for i in range(len(columns))]
    lines = ["  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths))) for r in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _output_file(path: str, flag: str) -> Path:
    """``path`` as a file a command may write (checked before any work), else an :class:`InputError`."""
    if os.path.isdir(path):
        raise InputError(f"{flag} {path!r} is a folder, not a file; give a file path (e.g. a new name inside it)")
    if os.path.exists(path) and not os.access(path, os.W_OK):
        raise InputError(f"{flag} {path!r} exists and is not writable; give another path")
    _writable_folder(Path(path).parent, path, flag)
    return Path(path)


def _output_dir(path: str, flag: str) -> Path:
    """``path`` as a folder a command may create or write into (checked before any work), else an
    :class:`InputError`."""
    if os.path.exists(path) and not os.path.isdir(path):
        raise InputError(f"{flag} {path!r} is a file, not a folder; give a folder path (new or existing)")
    _writable_folder(Path(path), path, flag)
    return Path(path)


def _writable_folder(folder: Path, path: str, flag: str) -> None:
    """``path`` must be given, and the nearest existing one of ``folder`` and its parents must be a
    writable folder."""
    if not path:
        raise InputError(f"{flag} needs a path, got an empty one")
    existing = next((p for p in (folder, *folder.parents) if os.path.exists(p)), None)
    if existing is None:
        return
    if not os.path.isdir(existing):
        raise InputError(f"{flag} {path!r} lies under {str(existing)!r}, a file, not a folder; give another path")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise InputError(f"{flag} {path!r}: folder {str(existing)!r} is not writable; give another path")


# ----------------------------------------------------------------------------------------------


def cmd_robots(args) -> int:
    from hybrid_collision.config import builtin_configs, load_config

    rows = []
    for name in builtin_configs():
        cfg = load_config(name)
        rows.append(
            {
                "name": name,
                "robot": cfg.robot.example_robot_data or cfg.robot.urdf,
                "capsule_pairs": len(cfg.capsule_pairs),
                "joint_space_pairs": len(cfg.joint_space_pairs),
            }
        )
    if args.json:
        _print_json({"robots": rows})
    else:
        print(_table(rows, [("name", "config", "s"), ("robot", "robot", "s"),
                            ("capsule_pairs", "capsule pairs", "d"),
                            ("joint_space_pairs", "joint-space pairs", "d")]))
    return 0


def cmd_fit_capsules(args) -> int:
    from hybrid_collision.capsules.bodies import capsule_report
    from hybrid_collision.config import load_config

    rows = capsule_report(load_config(args.robot))
    if args.json:
        _print_json({"capsules": rows})
        return 0
    for row in rows:
        row["name"] = row["link"] if row["capsule"] is None else f"{row['link']}#{row['capsule']}"
        row["radius_mm"] = 1e3 * row["radius"]
        row["length_mm"] = 1e3 * row["length"]
        row["volume_cm3"] = 1e6 * row["volume"]
        row["margin_mm"] = 1e3 * row["coverage_margin"]
        pv = row.get("paper_volume")
        row["paper_cm3"] = None if pv is None else 1e6 * pv
    print(_table(rows, [("name", "link", "s"), ("source", "source", "s"), ("radius_mm", "radius mm", ".2f"),
                        ("length_mm", "length mm", ".2f"), ("volume_cm3", "volume cm³", ".1f"),
                        ("margin_mm", "coverage margin mm", ".3f"), ("paper_cm3", "paper volume cm³", ".1f")]))
    print("coverage margin = max over mesh vertices of (distance to segment − radius); ≤ 0: every vertex inside")
    if any(row["capsule"] is not None for row in rows):
        print("link#i: capsule i of a link with several (the margin is that of their union)")
    return 0


def _read_q(args, nq_options) -> np.ndarray:
    if (args.q is None) == (args.q_file is None):
        raise InputError("give the configuration with --q V1 V2 ... or --q-file FILE (.npy or text, one q per row)")
    if args.q is not None:
        return np.array(args.q, dtype=float)
    try:
        if args.q_file.endswith(".npy"):
            return np.load(args.q_file, allow_pickle=False)
        return np.loadtxt(args.q_file, ndmin=2, delimiter=None)
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot read configurations from {args.q_file!r}: {exc}") from None


def cmd_evaluate(args) -> int:
    from hybrid_collision.model import load_model

    model = load_model(args.model, backend=args.backend)
    q = model.robot_q(_read_q(args, None), "q")
    out = model.evaluate(q, jacobians=args.jacobian)
    if args.json:
        _print_json({**out.as_dict(jacobians=args.jacobian), "backend": model.backend})
        return 0
    d = np.atleast_2d(out.distances)
    for i, row in enumerate(d):
        if len(d) > 1:
            print(f"configuration {i}:")
        for k, name in enumerate(out.pair_names):
            flag = "  COLLISION" if row[k] <= 0 else ""
            print(f"  {name:<45s} {row[k]: .6f} {out.units[k]}{flag}")
            if args.jacobian:
                jac = np.atleast_3d(out.jacobians.reshape(-1, len(out.pair_names), model.nq))[i, k]
                print("      J = [" + ", ".join(f"{x: .4f}" for x in jac) + "]")
    return 0


def _progress(args) -> bool | None:
    """Progress on stderr (:mod:`hybrid_collision.logs`): bars on a terminal, log lines with the elapsed time
    elsewhere; nothing with --json or --quiet."""
    return False if getattr(args, "json", False) or getattr(args, "quiet", False) else None


def _add_scheduler(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help=f"run {what} on this Dask scheduler (e.g. tcp://host:8786) instead of local processes: "
                        "the same output bit for bit (default: $HYBRID_COLLISION_SCHEDULER; unset or 'local': "
                        "local; pip install hybrid-collision[dask]; docs/cluster.md)")


def _add_quiet(p: argparse.ArgumentParser) -> None:
    p.add_argument("-q", "--quiet", action="store_true",
                   help="no progress on stderr, only warnings and errors (progress otherwise: bars on a terminal, "
                        "log lines with the elapsed time elsewhere)")


def cmd_build(args) -> int:
    from hybrid_collision.build import build_model
    from hybrid_collision.config import load_config

    from hybrid_collision.parallel import connect

    _output_file(args.output, "-o")
    scheduler = connect(args.scheduler)
    model = build_model(load_config(args.robot), seed=args.seed, jobs=args.jobs, progress=_progress(args),
                        pose_rounds=args.pose_rounds, scheduler=scheduler)
    path = model.save(args.output)
    summary = {"path": str(path), "pair_names": model.pair_names, "info": model.info,
               "reference_pose_warnings": model.info.get("reference_pose_warnings", [])}
    if args.json:
        from hybrid_collision.model import json_safe

        _print_json(json_safe(summary))
    else:
        print(f"wrote {path}: {model}")
        for name, pair in model.info.get("pairs", {}).items():
            m = pair.get("metrics") or {}
            print(f"  {name}: offset {pair['calibration']['offset']:.4f} rad, lost range "
                  f"{m.get('lost_range_pct', float('nan')):.2f} %, grid false negatives {m.get('false_negatives', '?')}")
        for e in model.info.get("reference_pose_warnings", []):
            clearance = "" if e.get("clearance") is None else f", meshes {e['clearance'] * 1000:.2f} mm apart"
            print(f"  warning: {e['pair']}: pose {e['pose']!r} {e['status'].replace('_', ' ')} "
                  f"(model {e['value']:.4g} rad{clearance}): {e.get('advice') or e['notes'][-1]}")
    return 0


def cmd_sample(args) -> int:
    from hybrid_collision.config import load_config, validate_against_robot
    from hybrid_collision.learning import sample_pair
    from hybrid_collision.parallel import connect

    _output_file(args.output, "-o")
    if args.plot:
        _output_dir(args.plot, "--plot")
    scheduler = connect(args.scheduler)
    config = load_config(args.robot)
    pair = config.joint_space_pair(args.pair)
    robot = config.robot.load()
    validate_against_robot(config, robot)
    dataset = sample_pair(robot, pair, seed=args.seed, jobs=args.jobs, progress=_progress(args),
                          n_random=args.random, n_surface=args.surface, grid=args.grid is not None,
                          grid_resolution=args.grid or None, scheduler=scheduler)
    path = dataset.save(args.output)
    figures = {}
    if args.plot:
        from hybrid_collision.jointspace.figures import figure_cartesian_distance, figure_joint_space_distance
        from hybrid_collision.learning import pair_from_config

        out_dir = Path(args.plot)
        out_dir.mkdir(parents=True, exist_ok=True)
        stem = pair.name.replace(":", "_").replace("+", "_")
        jpair = pair_from_config(robot, pair)
        if len(pair.joints) == 2:
            figures["fig2"] = str(figure_cartesian_distance(out_dir / f"fig2_{stem}.png", jpair, jobs=args.jobs))
        figures["fig3"] = str(figure_joint_space_distance(out_dir / f"fig3_{stem}.png", dataset, pair=jpair,
                                                          resolution=None if dataset.grid is not None else 100))
    meta = dataset.meta
    out = {"path": str(path), "n_random": meta["n_random"], "n_surface": meta["n_surface"],
           "seconds": dataset.run.get("seconds"), "oracle_calls": meta["oracle_calls"],
           "coverage": meta.get("coverage"), "figures": figures}
    if args.json:
        _print_json(out)
    else:
        print(f"wrote {path}: {out['n_random']} random + {out['n_surface']} surface points"
              f"{' + grid ' + 'x'.join(map(str, meta['grid_shape'])) if 'grid_shape' in meta else ''} "
              f"in {out['seconds']:.1f} s, {out['oracle_calls']} oracle calls")
        for name, fig in figures.items():
            print(f"  figure {name}: {fig}")
    return 0


def cmd_simulate(args) -> int:
    from hybrid_collision.model import load_model
    from hybrid_collision.simulation.figures import plot_simulation
    from hybrid_collision.simulation.run import simulate

    if args.no_safety and args.safety not in (None, "off"):
        raise InputError(f"--no-safety and --safety {args.safety} contradict each other; give one of them "
                         "(--no-safety is --safety off)")
    safety = "off" if args.no_safety else (args.safety or "spring")
    if args.plot:
        _output_file(args.plot, "--plot")
    model = load_model(args.model, backend=args.backend)
    options = {} if args.torque_limit is None else {"torque_limit": args.torque_limit}
    engine = getattr(args, "engine", None) or "stand"
    if engine == "mujoco":
        try:
            from hybrid_collision.integrations.mujoco_model import import_mujoco
            from hybrid_collision.simulation.mujoco_engine import simulate_mujoco as simulate

            import_mujoco()
        except ImportError as exc:
            raise InputError(f"--engine mujoco: {exc}") from None
    result = simulate(model, args.motion, safety=safety, duration=args.duration,
                      progress=_progress(args) is not False, **options)
    summary = result.summary()
    summary.setdefault("engine", engine)
    if args.plot:
        summary["plot"] = str(plot_simulation(result, args.plot))
    if args.json:
        from hybrid_collision.model import json_safe

        _print_json(json_safe(summary))
        return 0
    print(f"motion {result.motion}, safety {result.extras.get('safety_mode', 'on' if result.safety else 'off')}: "
          f"{result.steps} steps of 1 ms")
    if "cbf" in result.extras:
        cbf = result.extras["cbf"]
        print(f"  CBF-QP: {cbf['qp_steps']} steps solved by {cbf['solver']}, {cbf['infeasible_steps']} infeasible "
              f"(relaxed)" + (f", median solve {cbf['qp_solve_us_median']:.1f} µs" if cbf["qp_steps"] else ""))
    if "contact_steps" in result.extras:
        forces = result.extras["max_contact_force_by_pair"]
        print(f"  MuJoCo contact steps:          {result.extras['contact_steps']}"
              + (f"  ({', '.join(f'{k}: max {f:.2f} N' for k, f in forces.items())})" if forces else ""))
    print(f"  steps in exact mesh collision: {result.collision_steps}"
          + (f"  ({', '.join(sorted(result.collided_bodies))})" if result.collided_bodies else ""))
    if np.isfinite(result.min_mesh_distance):
        print(f"  min exact mesh distance:       {1e3 * result.min_mesh_distance:.2f} mm")
    print(f"  max safety torque:             {result.max_safety_torque:.3f} N·m")
    print(f"  tracking RMSE (outside the collision zone): {result.tracking_rmse:.4f} rad")
    closest = sorted(result.min_model_distance.items(), key=lambda kv: kv[1])[:5]
    print("  closest pairs (model distance): " + ", ".join(f"{k} {v:.4f}" for k, v in closest))
    if args.plot:
        print(f"  plot: {summary['plot']}")
    return 0


def cmd_view(args) -> int:
    import tempfile

    from hybrid_collision.model import load_model
    from hybrid_collision.validation import is_finite_real, positive_int
    from hybrid_collision.viewer.scene import SceneBuilder, build_scene

    html = _output_file(args.html, "--html") if args.html else None
    png = _output_file(args.png, "--png") if args.png else None
    for flag, value in (("--width", args.width), ("--height", args.height)):
        if positive_int(value, flag) > 8192:
            raise InputError(f"{flag} must be at most 8192 pixels, got {value}")
    if args.max_faces is not None:
        positive_int(args.max_faces, "--max-faces")
    if not (is_finite_real(args.fps) and 0 < args.fps <= 1000):
        raise InputError(f"--fps must be a number of frames per second in (0, 1000], got {args.fps}")
    if png is not None:
        from hybrid_collision.viewer.png import find_chromium, import_playwright

        import_playwright()
        find_chromium()
    if args.motion and args.q is not None:
        raise InputError("--q and --motion exclude each other: a motion starts from its own reference")
    # a pose needs a few distances: the numpy reference, no compile; a motion simulates 1 kHz steps
    backend = args.backend or (None if args.motion else "numpy")
    model = load_model(args.model, backend=backend)
    q = None if args.q is None else model.robot_q(np.array(args.q, dtype=float), "--q")
    builder = SceneBuilder(model, args.max_faces)
    runs = None
    if args.motion:
        from hybrid_collision.viewer.motion import motion_runs

        runs = motion_runs(model, args.motion, duration=args.duration, fps=args.fps)
    scene = build_scene(model, q, runs=runs, motion=args.motion, builder=builder)
    summary = scene.summary()
    if html is None and png is None:
        from hybrid_collision.viewer.server import serve

        def ready(url: str) -> None:
            if args.json:
                _print_json({**summary, "url": url})
                sys.stdout.flush()
            else:
                print(f"viewer of {model.name} at {url} (Ctrl-C stops it)", flush=True)

        serve(model, scene, builder, host=args.host, port=args.port, fps=args.fps, on_ready=ready)
        return 0
    from hybrid_collision.viewer.html import write_html

    with tempfile.TemporaryDirectory(prefix="hc-view-") as tmp:
        page = write_html(scene, html if html is not None else Path(tmp) / "scene.html")
        summary["html_bytes"] = page.stat().st_size
        if html is not None:
            summary["html"] = str(page)
        if png is not None:
            from hybrid_collision.viewer.png import write_png

            still, still_page = scene, page
            if scene.motion is not None:  # the picture: the moment the run without safety comes closest
                index = scene.closest_frame()
                still = scene.at(index)
                still_page = write_html(still, Path(tmp) / "still.html")
                summary["png_time"] = next(iter(scene.runs.values()))[index].t
            summary["png"] = str(write_png(still_page, png, json_safe(still.summary()), width=args.width,
                                           height=args.height))
    if args.json:
        _print_json(summary)
        return 0
    print(f"{model.name}: {summary['meshes']} meshes ({summary['mesh_faces']} triangles), "
          f"{summary['capsule_count']} capsules" + (f", motion {args.motion} with and without safety"
                                                     if args.motion else ""))
    if html is not None:
        print(f"  page: {summary['html']} ({summary['html_bytes'] / 1e6:.2f} MB)")
    if png is not None:
        print(f"  picture: {summary['png']}")
    return 0


def cmd_codegen(args) -> int:
    from hybrid_collision.codegen import generate_c
    from hybrid_collision.model import load_model

    _output_dir(args.output, "-o")
    model = load_model(args.model)
    result = generate_c(model, args.output, precision=args.precision, compile=args.compile)
    code = result.code if args.compile else result
    info = {"c": str(code.c_path), "h": str(code.h_path), "prefix": code.prefix, "precision": args.precision,
            "nq": model.nq, "n_pairs": len(model.pair_names)}
    if args.compile:
        info["library"] = str(result.library_path) if hasattr(result, "library_path") else None
    else:
        info["syntax_checked"] = bool(code.info.get("hybrid_model", {}).get("syntax_checked"))
    if args.json:
        _print_json(info)
    else:
        print(f"wrote {info['c']} and {info['h']} (prefix {info['prefix']}, {args.precision})")
        if args.compile:
            print(f"compiled {info['library']}")
        elif info["syntax_checked"]:
            print("checked that they compile (strict C89 flags)")
        else:
            print("no C compiler found: the files were not compile-checked")
    return 0


def cmd_bench(args) -> int:
    from hybrid_collision.codegen import bench_model
    from hybrid_collision.model import json_safe, load_model

    if args.out_dir:
        _output_dir(args.out_dir, "--out-dir")
    result = json_safe(bench_model(load_model(args.model, backend=args.backend), out_dir=args.out_dir))
    if args.json:
        _print_json(result)
        return 0
    print(f"machine: {result['machine']}")
    print(f"model {result['model']}: {result['pairs']} pairs ({result['capsule_pairs']} capsule), backend "
          f"{result['backend']!r}; µs per configuration")
    peer = result.get("peer_us")

    def vs(value, base):
        return f"  ({value / base:.2f}× the peer)" if value is not None and base else ""

    rows = [
        ("python, one q, d + J", result.get("python_us"), peer),
        ("python, one q, d only", result.get("python_distances_us"), peer),
        ("python, one q, out=", result.get("python_out_us"), peer),
        ("python safety torque", result.get("torque_us"), None),
        (f"python, batch of {result.get('python_batch')}", result.get("python_batch_us"), result.get("peer_batch_us")),
        ("python, batch, d only", result.get("python_batch_distances_us"), result.get("peer_batch_us")),
        ("numpy reference, one q", result.get("numpy_us"), None),
        ("peer: pin + coal capsules, d only", peer, None),
        ("peer, looped over the batch", result.get("peer_batch_us"), None),
        ("C, one call", result.get("c_us"), None), ("C, batch loop", result.get("c_batch_us"), None),
        ("C safety torque", result.get("c_torque_us"), None),
        ("coal exact meshes", result.get("coal_mesh_us"), None),
    ]
    for label, value, base in rows:
        if value is not None:
            print(f"  {label:<34s} {value:12.3f} µs{vs(value, base)}")
    if result.get("python_batch_configs_per_s"):
        print(f"  batch throughput: {result['python_batch_configs_per_s']:,.0f} configurations/s")
    return 0


def cmd_demo(args) -> int:
    from hybrid_collision.demo import run_demo

    out = _output_dir(args.output, "-o")
    summary = run_demo(args.robot, out, quick=args.quick, force=args.force, seed=args.seed,
                       jobs=args.jobs, progress=_progress(args))
    if args.json:
        _print_json(summary)
    else:
        print(f"report: {out / 'report.md'}  summary: {out / 'summary.json'}  ({summary['seconds']:.0f} s)")
    return 0


def cmd_init(args) -> int:
    from hybrid_collision.init_config import DEFAULT_SAMPLES, init_config
    from hybrid_collision.model import json_safe

    path = _output_file(args.output, "-o")
    if args.samples is not None and args.samples < 1:
        raise InputError(f"--samples must be a positive integer, got {args.samples}")
    threshold = args.lost_range_threshold
    if threshold is not None and not 0.0 <= threshold <= 1.0:
        raise InputError(f"--lost-range-threshold must be a share in [0, 1], got {threshold}")
    from hybrid_collision.parallel import connect

    scheduler = connect(args.scheduler)
    result = init_config(args.robot, path, srdf=args.srdf, package_dirs=args.package_dir or None,
                         samples=DEFAULT_SAMPLES if args.samples is None else args.samples, seed=args.seed,
                         lost_range_threshold=threshold, progress=_progress(args), scheduler=scheduler)
    keep = ("a", "b", "bodies_a", "bodies_b", "joints", "reason", "mesh_collision_pct", "capsule_lost_pct",
            "mirror_of", "mirror_signs")
    summary = {
        "path": result.path,
        "robot": result.robot,
        "capsule_pairs": [{k: p[k] for k in keep if k in p} for p in result.capsule_pairs],
        "joint_space_pairs": [{k: p[k] for k in keep if k in p} for p in result.joint_space_pairs],
        "skipped": result.skipped,
        "samples": result.samples,
        "seed": result.seed,
        "seconds": result.seconds,
        "mirror_seconds": result.mirror_seconds,
    }
    if args.json:
        _print_json(json_safe(summary))
        return 0
    print(f"wrote {result.path}: {len(result.capsule_pairs)} capsule pairs, {len(result.joint_space_pairs)} "
          f"joint-space pairs, {len(result.skipped)} pairs skipped ({result.samples} samples, "
          f"{result.seconds:.1f} s)")
    for p in result.joint_space_pairs:
        mirror = f" (mirror of {p['mirror_of']})" if p.get("mirror_of") else ""
        print(f"  joint-space {'+'.join(p['bodies_a'])}:{'+'.join(p['bodies_b'])} over {', '.join(p['joints'])}{mirror}")
    print(f"next: hybrid-collision build {result.path} -o {Path(result.path).with_suffix('.npz')}")
    return 0


#: train's flags that set an approximator option (the dest is the option's name, ``architecture``
#: standing for the MLP's ``hidden``); each applies to the methods whose constructor takes it
_METHOD_OPTIONS = ("hidden", "architecture", "max_iter", "tune_threads", "n_restarts", "max_samples", "n_support",
                   "C", "epsilon", "gamma", "n_coefficients")


def _train_options(args) -> dict:
    """The approximator options of train's flags; a flag the chosen method does not take is an error
    that names the methods that do (never silently dropped)."""
    from hybrid_collision.approximators import REGISTRY

    options: dict = {} if args.recipe is None else {"recipe": args.recipe}
    params = {name: set(cls._param_names()) | ({"architecture"} if "hidden" in cls._param_names() else set())
              for name, cls in REGISTRY.items()}
    for key in (*_METHOD_OPTIONS, *(kw["dest"] for _, kw in _tuning_flags())):
        value = getattr(args, key)
        if value is None:
            continue
        if key not in params[args.method]:
            takers = [m for m in sorted(params) if key in params[m]]
            raise InputError(f"--{key.replace('_', '-')} is an option of {', '.join(takers)}, not of "
                             f"--method {args.method}: drop it or choose --method {takers[0]}")
        options[key] = value
    return options


def _recipes():
    from hybrid_collision.training.recipes import recipes

    return recipes().values()


def _tuning_flags():
    """(flag, argparse keywords) of every lost-range tuning setting, from :class:`LostRangeTuning` — its
    names, types, defaults and help: ``--tune-iter`` (its ``iterations``, one count per L-BFGS run) and
    ``--tune-<setting>``, the MLP's ``tune_*`` parameters."""
    from dataclasses import fields

    from hybrid_collision.training.lost_range_tuning import LostRangeTuning

    out = []
    for f in fields(LostRangeTuning):
        name = "iter" if f.name == "iterations" else f.name
        kw = {"type": int if f.name == "iterations" else float, "dest": "tune_" + name,
              "help": f"mlp: {f.metadata['help']} (default {f.default})"}
        if f.name == "iterations":
            kw.update(nargs="+", metavar="N")
        else:
            kw["metavar"] = name.split("_")[-1].upper()
        out.append(("--tune-" + name.replace("_", "-"), kw))
    return out


def _calibration_flags():
    """(setting, flag, argparse keywords) of every calibration setting but ``search`` (that one
    is ``--no-search``), from :class:`CalibrationSettings` — its names, types, defaults, help."""
    from dataclasses import fields

    from hybrid_collision.training.calibration import MARGINS, CalibrationSettings

    kinds = {"str": str, "int": int, "float": float, "float | None": float}
    out = []
    for f in fields(CalibrationSettings):
        if f.name == "search":
            continue
        default = "" if f.default is None else f" (default {f.default})"
        kw = {"type": kinds[f.type], "dest": "calibration_" + f.name, "metavar": f.name.split("_")[-1].upper(),
              "help": f"calibration: {f.metadata['help']}{default}"}
        if f.name == "margin":
            kw["choices"] = MARGINS
        out.append((f, "--calibration-" + f.name.replace("_", "-"), kw))
    return out


def _calibration_options(args) -> dict:
    """``--no-search`` and the ``--calibration-*`` flags given → ``calibration`` settings
    (validated by the pipeline, :class:`CalibrationSettings`)."""
    out = {f.name: getattr(args, "calibration_" + f.name) for f, _, _ in _calibration_flags()
           if getattr(args, "calibration_" + f.name) is not None}
    if args.no_search:
        out["search"] = False
    return out


def cmd_train(args) -> int:
    from hybrid_collision.model import json_safe
    from hybrid_collision.learning import train_file

    _output_file(args.output, "-o")
    result = json_safe(train_file(args.dataset, args.method, _train_options(args), seed=args.seed,
                                  out_path=args.output, calibration=_calibration_options(args),
                                  progress=_progress(args) is not False))
    if args.json:
        _print_json(result)
        return 0
    print(f"wrote {args.output}: {result['method']} {result['architecture']} ({result['n_params']} parameters)")
    print(f"  conservative offset {result['offset']:.4f}, RMSE {result.get('rmse')}, "
          f"grid false negatives {result.get('false_negatives')}, lost range {result.get('lost_range_pct')} %")
    return 0


def cmd_table1(args) -> int:
    from hybrid_collision.model import json_safe
    from hybrid_collision.parallel import connect
    from hybrid_collision_repro.table1 import run_table1

    _output_dir(args.output, "-o")
    scheduler = connect(args.scheduler)
    result = json_safe(run_table1(quick=args.quick, out_dir=args.output, seed=args.seed, jobs=args.jobs,
                                  progress=_progress(args), pairs=args.pairs, scheduler=scheduler,
                                  search=False if args.no_search else None))
    if args.json:
        _print_json(result)
        return 0
    print(_table(result["rows"], [("pair", "pair", "s"), ("method", "method", "s"), ("architecture", "architecture", "s"),
                                  ("n_params", "params", "d"), ("false_negatives", "FN", "d"),
                                  ("lost_range_pct", "lost range %", ".2f"),
                                  ("paper_lost_range_pct", "paper %", ".3g"), ("us_per_call", "µs/call", ".2f")]))
    print(f"{result.get('seconds', 0):.0f} s; Markdown: {result.get('markdown')}")
    return 0


# ----------------------------------------------------------------------------------------------


class _Table1Pairs:
    """The pair keys of Table I as text, looked up only when a help text is printed: the experiments
    (:mod:`hybrid_collision_repro`) are imported by ``table1`` alone."""

    def __str__(self) -> str:
        from hybrid_collision_repro.table1 import PAIRS

        return ", ".join(PAIRS)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="hybrid-collision",
        description="Self-collision distances, Jacobians, safety torque and C code for robots "
        "(capsules for far pairs, learned joint-space distances for close pairs).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("robots", help="list the built-in robot configs")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_robots)

    p = sub.add_parser("fit-capsules", help="fit conservative capsules around each link's meshes")
    p.add_argument("robot", metavar="ROBOT", help="built-in config name (e.g. solo12) or a TOML path")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_fit_capsules)
    p = sub.add_parser("evaluate", help="distances (and Jacobians) of every pair at q")
    p.add_argument("model", metavar="MODEL", help="built-in model name (e.g. solo12) or a model file")
    p.add_argument("--q", type=float, nargs="+", metavar="V",
                   help="one configuration: the actuated joints (or a full floating-base q)")
    p.add_argument("--q-file", metavar="FILE", help="configurations, one per row (.npy or text)")
    p.add_argument("--jacobian", action="store_true", help="also the Jacobian rows (w.r.t. joint velocities)")
    p.add_argument("--backend", choices=["auto", "c", "casadi", "numpy"],
                   help="where distances are computed: the compiled C (default where a compiler works), CasADi, or the "
                        "numpy reference (default: $HYBRID_COLLISION_BACKEND or auto)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_evaluate)
    p = sub.add_parser("build", help="the whole pipeline (capsules, sampling, training, calibration) → one model file")
    p.add_argument("robot", metavar="ROBOT", help="built-in config name (e.g. solo12) or a TOML path")
    p.add_argument("-o", "--output", required=True, metavar="FILE", help="model file to write (.npz)")
    p.add_argument("--seed", type=int, default=0, help="seed of every sampler and trainer (default 0)")
    p.add_argument("--jobs", type=int, default=1,
                   help="worker processes: the learned pairs are built J at a time, one per process (a single "
                        "learned pair: the collision oracle's large batches); the same model for any J "
                        "(default 1; the exact checks already run on a thread per core)")
    _add_scheduler(p, "the collision oracle's chunks")
    p.add_argument("--pose-rounds", type=int, default=3, metavar="N",
                   help="rounds of samples and refit for a free rest/SRDF pose a learned pair calls colliding "
                        "(default 3; 0: check and report only)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    _add_quiet(p)
    p.set_defaults(func=cmd_build)

    p = sub.add_parser("sample", help="joint-space dataset of a close pair (surface sampling, signed distance)")
    p.add_argument("robot", metavar="ROBOT", help="built-in config name (e.g. solo12) or a TOML path")
    p.add_argument("--pair", required=True, metavar="NAME", help="joint-space pair, e.g. base_link:FL_UPPER_LEG")
    p.add_argument("-o", "--output", required=True, metavar="FILE", help="dataset file to write (.npz)")
    p.add_argument("--random", type=int, metavar="N", help="random configurations (default: the config's)")
    p.add_argument("--surface", type=int, metavar="M", help="surface points (default: the config's)")
    p.add_argument("--grid", type=int, nargs="?", const=0, metavar="RES",
                   help="also label a uniform test grid (RES per joint; default: the config's)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--jobs", type=int, default=1,
                   help="worker processes for the collision oracle's large batches (default 1; its checks already "
                        "run on a thread per core)")
    _add_scheduler(p, "the collision oracle's chunks")
    p.add_argument("--plot", metavar="DIR", help="write the paper's Fig. 2/3 views of the dataset to DIR")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    _add_quiet(p)
    p.set_defaults(func=cmd_sample)

    p = sub.add_parser("simulate", help="a paper motion on the stand (or in MuJoCo), with or without the safety layer")
    p.add_argument("model", metavar="MODEL", help="built-in model name (e.g. solo12) or a model file")
    p.add_argument("--motion", required=True, choices=["crossing-feet", "shoulder"])
    p.add_argument("--safety", choices=["spring", "cbf", "off"],
                   help="the safety layer: the paper's repulsive spring (eq. 9-10, default), the CBF-QP torque filter, "
                        "or none")
    p.add_argument("--no-safety", action="store_true", help="run the PD tracker alone (= --safety off)")
    p.add_argument("--engine", choices=["stand", "mujoco"], default="stand",
                   help="stand: Pinocchio's dynamics, no contacts (default); mujoco: MuJoCo with contacts between the "
                        "model's pairs, counted (contact_steps) beside coal's mesh collisions "
                        "(pip install hybrid-collision[mujoco])")
    p.add_argument("--duration", type=float, help="seconds to simulate (default: the motion's)")
    p.add_argument("--torque-limit", type=float, help="per-joint actuator limit, N·m (default 2.7)")
    p.add_argument("--plot", metavar="FILE", help="write paper Fig. 8/9-style plots (PNG)")
    p.add_argument("--backend", choices=["auto", "c", "casadi", "numpy"],
                   help="where distances are computed: the compiled C (default where a compiler works), CasADi, or the "
                        "numpy reference (default: $HYBRID_COLLISION_BACKEND or auto)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_simulate)
    p = sub.add_parser("view", help="3-D view in the browser: meshes, capsules, pairs coloured by distance "
                                    "(live server, static page or picture)")
    p.add_argument("model", metavar="MODEL", help="built-in model name (e.g. solo12) or a model file")
    p.add_argument("--q", type=float, nargs="+", metavar="V",
                   help="the configuration shown: the actuated joints (or a full floating-base q); default: the "
                        "middle of each joint's limits where they span at most a turn, else 0")
    p.add_argument("--motion", choices=["crossing-feet", "shoulder"],
                   help="play a simulated paper motion, without and with the safety layer side by side")
    p.add_argument("--duration", type=float, help="seconds of the motion (default: the motion's)")
    p.add_argument("--fps", type=float, default=25.0, help="frames per second of the playback (default 25)")
    p.add_argument("--html", metavar="FILE", help="write a self-contained static page (no server) instead of serving")
    p.add_argument("--png", metavar="FILE",
                   help="write a picture of the page, rendered by headless Chromium (Debian's chromium); the scene "
                        "summary is in its text chunk 'hybrid-collision-scene'")
    p.add_argument("--width", type=int, default=1200, help="--png: width in pixels (default 1200)")
    p.add_argument("--height", type=int, default=800, help="--png: height in pixels (default 800)")
    p.add_argument("--max-faces", type=int, metavar="N",
                   help="decimate the robot's meshes to at most N triangles in total (default: as loaded)")
    p.add_argument("--host", default="127.0.0.1", help="live server: address to listen on (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=8080, help="live server: port (default 8080, the next free one if taken)")
    p.add_argument("--backend", choices=["auto", "c", "casadi", "numpy"],
                   help="where distances are computed (default: numpy for a pose, no compile; for --motion "
                        "$HYBRID_COLLISION_BACKEND or auto)")
    p.add_argument("--json", action="store_true", help="print one JSON object (the scene summary)")
    p.set_defaults(func=cmd_view)
    p = sub.add_parser("codegen", help="ANSI-C (C89) code of the whole model: distances, Jacobians, safety torque")
    p.add_argument("model", metavar="MODEL", help="built-in model name (e.g. solo12) or a model file")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="folder for the .c/.h (and the library)")
    p.add_argument("--precision", choices=["double", "float"], default="double")
    p.add_argument("--compile", action="store_true", help="also compile a shared library (strict C89 flags)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_codegen)

    p = sub.add_parser("bench", help="timings: Python, the Pinocchio + coal capsule peer, compiled C, coal meshes (same run)")
    p.add_argument("model", metavar="MODEL", help="built-in model name (e.g. solo12) or a model file")
    p.add_argument("--out-dir", metavar="DIR", help="where to build the C (default: a temporary folder)")
    p.add_argument("--backend", choices=["auto", "c", "casadi", "numpy"],
                   help="where distances are computed: the compiled C (default where a compiler works), CasADi, or the "
                        "numpy reference (default: $HYBRID_COLLISION_BACKEND or auto)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_bench)
    p = sub.add_parser("train", help="fit, calibrate and score an approximator on a dataset")
    p.add_argument("dataset", metavar="DATASET", help="a dataset file from `hybrid-collision sample`")
    p.add_argument("--method", required=True, choices=["mlp", "svr", "fourier"])
    p.add_argument("-o", "--output", required=True, metavar="FILE", help="approximator file to write (.npz)")
    p.add_argument("--hidden", type=int, nargs="+", metavar="N", help="mlp: hidden layer widths, e.g. 48 18")
    p.add_argument("--architecture", metavar="ARCH", help="mlp: the paper's notation, e.g. [4,8,1]")
    p.add_argument("--recipe", metavar="NAME", help="a named recipe of options (the flags given win): "
                   + "; ".join(f"{r.name} ({r.method}): {r.description}" for r in _recipes()))
    p.add_argument("--max-iter", type=int, help="mlp: L-BFGS iterations of the squared-error fit")
    for flag, kw in _tuning_flags():
        p.add_argument(flag, **kw)
    p.add_argument("--tune-threads", type=int,
                   help="mlp: threads of the tuning (default 1; the same model for any number)")
    p.add_argument("--n-restarts", type=int, help="mlp: independent initialisations, best by lost-range proxy")
    p.add_argument("--max-samples", type=int,
                   help="mlp: train on at most this many samples, dropping far-field ones (default 50000)")
    p.add_argument("--n-support", type=int, help="svr: target number of support vectors (e.g. 313, 47)")
    p.add_argument("--C", type=float, help="svr: regularisation")
    p.add_argument("--epsilon", type=float, help="svr: tube width")
    p.add_argument("--gamma", type=float, help="svr: RBF width")
    p.add_argument("--n-coefficients", type=int, help="fourier: kept coefficients (e.g. 112, 47, 26)")
    p.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    p.add_argument("--no-search", action="store_true", help="calibrate without the exact-oracle search (faster)")
    for _, flag, kw in _calibration_flags():
        p.add_argument(flag, **kw)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    _add_quiet(p)
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("table1", help="the paper's Table I, reproduced (Solo12 2-D/3-D shoulders, Talos)")
    p.add_argument("--quick", action="store_true", help="smaller datasets (≤ 5 minutes)")
    pairs = p.add_argument("--pairs", metavar="KEYS",
                           help="only these pair blocks, comma-separated: %(pair_keys)s (default: all)")
    pairs.pair_keys = _Table1Pairs()  # argparse formats %(name)s from the action's attributes
    p.add_argument("--no-search", action="store_true",
                   help="calibrate every row with the oracle-free tangent bound, no exact-oracle search (faster)")
    p.add_argument("-o", "--output", default="out/table1", metavar="DIR", help="output folder (default out/table1)")
    p.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    p.add_argument("--jobs", type=int, default=2, help="processes (default 2)")
    _add_scheduler(p, "the collision oracle's chunks and the rows' fits")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    _add_quiet(p)
    p.set_defaults(func=cmd_table1)

    p = sub.add_parser("init", help="write a first collision config (TOML) for a robot, found by sampling")
    p.add_argument("robot", metavar="ROBOT", help="an example-robot-data name (e.g. solo12, panda, ur5) or a URDF path")
    p.add_argument("-o", "--output", required=True, metavar="FILE", help="config file to write (.toml)")
    p.add_argument("--srdf", metavar="FILE", help="SRDF whose Adjacent entries are skipped (default: the robot's)")
    p.add_argument("--package-dir", action="append", metavar="DIR",
                   help="where package:// mesh URIs of a URDF resolve (repeatable; default: the URDF's folder)")
    p.add_argument("--samples", type=int, metavar="N",
                   help="random configurations within the joint limits (default 3000)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--lost-range-threshold", type=float, metavar="SHARE",
                   help="a pair with 1-3 joints between its bodies becomes a joint-space pair when its capsules "
                        "collide in at least this share of the mesh-free samples (default: 0.03 for 1-2 joints, "
                        "0.05 for 3)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    _add_quiet(p)
    _add_scheduler(p, "the exact labelling of the samples (chunks of 256 configurations)")
    p.set_defaults(func=cmd_init)

    p = sub.add_parser("demo", help="the main job: build, codegen, simulate, benchmark, report")
    p.add_argument("robot", nargs="?", default="solo12_paper", metavar="ROBOT",
                   help="built-in config name or TOML path (default solo12_paper: the paper's 24 pairs)")
    p.add_argument("-o", "--output", default="out/demo", metavar="DIR", help="output folder (default out/demo)")
    p.add_argument("--quick", action="store_true", help="smaller datasets and grids (a few minutes)")
    p.add_argument("--force", action="store_true", help="rebuild every cached step")
    p.add_argument("--seed", type=int, default=0, help="seed of every sampler and trainer (default 0)")
    p.add_argument("--jobs", type=int, default=2, help="processes for the collision oracle (default 2)")
    p.add_argument("--json", action="store_true", help="print the summary (summary.json) as one JSON object")
    _add_quiet(p)
    p.set_defaults(func=cmd_demo)
    return parser


class UsageError(InputError):
    """A command line argparse refuses (unknown flag, missing argument, bad choice)."""

    def __init__(self, parser: argparse.ArgumentParser, message: str):
        super().__init__(message)
        self.parser = parser


class _Parser(argparse.ArgumentParser):
    """argparse whose usage errors reach :func:`main` as :class:`UsageError` (for ``--json``)."""

    def error(self, message: str):
        raise UsageError(self, message)


def _fail(message: str, exc: BaseException, as_json: bool, code: int = 2) -> int:
    """``message`` on stderr and, with ``--json``, ``{"error", "kind"}`` on stdout."""
    print(message, file=sys.stderr)
    if as_json:
        _print_json({"error": str(exc) or message, "kind": type(exc).__name__})
    return code


def main(argv: list[str] | None = None) -> int:
    """Run one command; exit code 0, 2 (bad input), 130 (interrupted) or 141 (stdout closed)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    as_json = "--json" in argv
    try:
        try:
            args = build_parser().parse_args(argv)
        except UsageError as exc:
            exc.parser.print_usage(sys.stderr)
            return _fail(f"{exc.parser.prog}: error: {exc}", exc, as_json)
        configure_logging(quiet=_progress(args) is False)
        try:
            code = int(args.func(args) or 0)
            sys.stdout.flush()
            return code
        except HybridCollisionError as exc:
            return _fail(f"hybrid-collision {args.command}: error: {exc}", exc, as_json)
        finally:
            unconfigure_logging()
    except KeyboardInterrupt as exc:
        return _fail("interrupted", exc, as_json, code=130)
    except BrokenPipeError:
        # the reader of stdout went away (`... | head`): stop quietly, without a second error at exit
        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (OSError, ValueError):
            pass
        return 141


if __name__ == "__main__":
    sys.exit(main())
