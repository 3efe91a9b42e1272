"""Plots of simulation runs, after paper Fig. 8 (reference vs achieved foot paths) and Fig. 9
(distance vs its threshold d0 and the safety torque over time). Every function takes an output
path, writes the figure there (format from the suffix) and returns the path."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hybrid_collision.errors import InputError
from hybrid_collision.files import save_figure


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _series(result):
    if result.series is None:
        raise InputError("this SimulationResult carries no time series; run simulate() again to plot it")
    return result.series


def focus_pair(result) -> int:
    """Index of the pair to show: the most often active one, else the one that came closest."""
    s = _series(result)
    active = s.active.sum(axis=0)
    if active.max() > 0:
        return int(np.argmax(active))
    return int(np.argmin((s.distances - s.d0).min(axis=0)))


def _pair_index(result, pair: str | None) -> int:
    s = _series(result)
    if pair is None:
        return focus_pair(result)
    if pair not in s.pair_names:
        raise InputError(f"no pair {pair!r}; pairs are: {', '.join(s.pair_names)}")
    return s.pair_names.index(pair)


def draw_foot_paths(ax, result, baseline=None) -> None:
    """Fig. 8 panel: reference (dashed) and achieved (full) foot paths in the horizontal plane;
    ``baseline`` (typically the run without safety) thin, its mesh-collision steps marked."""
    s = _series(result)
    colours = ["tab:blue", "tab:orange", "tab:green", "tab:red"]
    for f, frame in enumerate(s.foot_frames):
        c = colours[f % len(colours)]
        ax.plot(s.foot_ref[:, f, 0], s.foot_ref[:, f, 1], "--", color=c, lw=1.2, label=f"{frame} reference")
        label = f"{frame} {'with' if result.safety else 'without'} safety"
        ax.plot(s.foot[:, f, 0], s.foot[:, f, 1], "-", color=c, lw=1.8, label=label)
        if baseline is not None:
            b = _series(baseline)
            ax.plot(b.foot[:, f, 0], b.foot[:, f, 1], "-", color=c, lw=0.7, alpha=0.5,
                    label=f"{frame} {'with' if baseline.safety else 'without'} safety")
            hit = b.in_collision
            if hit.any():
                ax.plot(b.foot[hit, f, 0], b.foot[hit, f, 1], "x", color="k", ms=3, alpha=0.6,
                        label="mesh collision" if f == 0 else None)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(f"{result.motion}: foot paths")
    ax.legend(fontsize=6, loc="best")


def draw_distance(ax, result, pair: str | None = None, baseline=None) -> None:
    """Fig. 9 top: the pair's model distance over time against its threshold d0."""
    s = _series(result)
    k = _pair_index(result, pair)
    unit = s.units[k]
    ax.plot(s.t, s.distances[:, k], "-", color="tab:blue", label="with safety" if result.safety else "without safety")
    ax.plot(s.t, s.reference_distances[:, k], "--", color="tab:gray", lw=1, label="reference")
    if baseline is not None:
        b = _series(baseline)
        ax.plot(b.t, b.distances[:, k], "-", color="tab:red", lw=0.8, alpha=0.7,
                label="with safety" if baseline.safety else "without safety")
    ax.axhline(s.d0[k], color="k", ls=":", lw=1, label=f"d0 = {s.d0[k]:g} {unit}")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.fill_between(s.t, 0, 1, where=s.active[:, k], color="tab:orange", alpha=0.15,
                    transform=ax.get_xaxis_transform(), label="active")
    ax.set_ylabel(f"distance ({unit})")
    ax.set_title(s.pair_names[k])
    ax.legend(fontsize=6, loc="best")


def draw_safety_torque(ax, result) -> None:
    """Fig. 9 bottom: the safety torque of the moving legs' joints over time."""
    s = _series(result)
    for j in s.moving_joints:
        ax.plot(s.t, s.safety_torque[:, j], lw=1, label=s.joint_names[j])
    ax.set_xlabel("t (s)")
    ax.set_ylabel("safety torque, all pairs (N·m)")
    ax.legend(fontsize=6, loc="best", ncol=2)


def _save(fig, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=130)
    _pyplot().close(fig)
    return path


def plot_fig8(runs: list[tuple], path) -> Path:
    """Paper Fig. 8: one panel per motion, ``runs`` = [(with_safety, without_safety_or_None), ...]."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(runs), figsize=(5.2 * len(runs), 4.6), squeeze=False)
    for ax, (main, baseline) in zip(axes[0], runs):
        draw_foot_paths(ax, main, baseline)
    fig.tight_layout()
    return _save(fig, path)


def plot_fig9(result, path, pair: str | None = None, baseline=None) -> Path:
    """Paper Fig. 9: (top) distance vs d0, (bottom) safety torque, for one pair of one run."""
    plt = _pyplot()
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    draw_distance(top, result, pair, baseline)
    draw_safety_torque(bottom, result)
    fig.tight_layout()
    return _save(fig, path)


def plot_simulation(result, path, baseline=None, pair: str | None = None) -> Path:
    """One run (what ``hybrid-collision simulate --plot FILE`` draws): foot paths, the focus
    pair's distance vs d0, and the safety torque; ``baseline``: an optional second run to overlay."""
    plt = _pyplot()
    fig = plt.figure(figsize=(11, 5.5))
    grid = fig.add_gridspec(2, 2, width_ratios=(1, 1.3))
    draw_foot_paths(fig.add_subplot(grid[:, 0]), result, baseline)
    top = fig.add_subplot(grid[0, 1])
    draw_distance(top, result, pair, baseline)
    draw_safety_torque(fig.add_subplot(grid[1, 1], sharex=top), result)
    fig.suptitle(f"{result.motion}, safety {'on' if result.safety else 'off'}: "
                 f"{result.collision_steps} mesh-collision steps", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)
