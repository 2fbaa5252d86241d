"""PNG plots where a person would rather look than read (the lab's rqt_plot captures)."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dezniro.plan.grid import Footprint, dilate, footprint_mask
from dezniro.plan.paths import path_length


def _writable_matplotlib_home() -> None:
    """matplotlib prints two warnings when it cannot make its config or cache folder (a read-only ``$HOME``),
    which would surround a command's one-line error: give it a private folder first, as it would itself."""
    if "MPLCONFIGDIR" in os.environ:
        return
    home = Path(os.environ.get("HOME") or tempfile.gettempdir())
    for base, fallback in (("XDG_CONFIG_HOME", ".config"), ("XDG_CACHE_HOME", ".cache")):
        folder = Path(os.environ.get(base) or home / fallback) / "matplotlib"
        try:
            folder.mkdir(parents=True, exist_ok=True)
            usable = os.access(folder, os.W_OK)
        except OSError:
            usable = False
        if not usable:
            private = Path(tempfile.gettempdir()) / f"dezniro-matplotlib-{os.getuid()}"
            private.mkdir(mode=0o700, exist_ok=True)
            os.environ["MPLCONFIGDIR"] = str(private)
            return


def new_figure(nrows: int = 1, ncols: int = 1, figsize: tuple[float, float] = (8.0, 4.0), **kw: Any) -> tuple[Any, Any]:
    """A figure and its axes (as ``pyplot.subplots`` gives them) made without pyplot: matplotlib is imported
    by the first plot of a run, not by every command that might plot (0.4 s of a short run's start), and a
    figure nobody registered needs no closing."""
    _writable_matplotlib_home()
    from matplotlib.figure import Figure  # Agg renders it: no GUI backend is ever chosen

    fig = Figure(figsize=figsize)
    return fig, fig.subplots(nrows, ncols, **kw)


def save(fig: Any, path: Path) -> str:
    """Write a figure atomically (temp file, then rename); returns the file name."""
    tmp = path.with_name(f".{path.stem}.partial{path.suffix}")
    try:
        fig.savefig(tmp, dpi=100)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path.name


def plot_arm_run(arrays: Mapping[str, NDArray[np.float64]], joints: Sequence[str], out_dir: Path) -> list[str]:
    """Joint error over time, one panel per joint, and the end-effector error against its target."""
    t = arrays["time"]
    err = arrays["target/q_ref"] - arrays["qpos"]
    fig, axes = new_figure(len(joints), 1, figsize=(8, 2.2 * len(joints)), sharex=True)
    for ax, j, name in zip(np.atleast_1d(axes), range(len(joints)), joints):
        ax.plot(t, err[:, j], lw=1.2)
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_ylabel(f"{name} error [rad]")
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[-1].set_xlabel("time [s]")
    fig.suptitle("joint error (reference − measured)")
    fig.tight_layout()
    files = [save(fig, out_dir / "joint_error.png")]

    fig, ax = new_figure(figsize=(8, 3))
    ax.plot(t, np.linalg.norm(arrays["pos/ee"] - arrays["target/xyz"], axis=1), label="to the target")
    ax.plot(t, np.linalg.norm(arrays["pos/ee"] - arrays["target/ee_ref"], axis=1), label="to the reference")
    if "baseline/pos/ee" in arrays:
        base = arrays["baseline/pos/ee"]
        ax.plot(t, np.linalg.norm(base - arrays["target/ee_ref"], axis=1), "--", label="baseline to the reference")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("end-effector error [m]")
    ax.set_yscale("log")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    fig.tight_layout()
    files.append(save(fig, out_dir / "ee_error.png"))
    return files


def plot_tracking(arrays: Mapping[str, NDArray[np.float64]], side: str, out_dir: Path) -> list[str]:
    """The velocity lab's tracking figure: desired and actual hand position per axis, and the position and
    orientation error over time."""
    t = arrays["time"]
    pos, ref = arrays[f"pos/{side}/tcp"], arrays["target/tcp_pos"]
    quat, qref = arrays[f"quat/{side}/tcp"], arrays["target/tcp_quat"]
    fig, axes = new_figure(5, 1, figsize=(8, 11), sharex=True)
    for k, axis in enumerate("xyz"):
        axes[k].plot(t, ref[:, k], "--", lw=1.2, label="desired")
        axes[k].plot(t, pos[:, k], lw=1.0, label="actual")
        axes[k].set_ylabel(f"{axis} [m]")
        axes[k].grid(alpha=0.3)
    axes[0].legend(loc="upper right")
    axes[3].plot(t, np.linalg.norm(pos - ref, axis=1) * 1e3)
    axes[3].set_ylabel("position error [mm]")
    axes[3].grid(alpha=0.3)
    angle = np.degrees(2 * np.arccos(np.clip(np.abs(np.sum(quat * qref, axis=1)), 0.0, 1.0)))
    axes[4].plot(t, angle)
    axes[4].set_ylabel("orientation error [deg]")
    axes[4].set_xlabel("time [s]")
    axes[4].grid(alpha=0.3)
    fig.suptitle(f"{side} hand: reference and measured")
    fig.tight_layout()
    return [save(fig, out_dir / "tracking.png")]


def plot_sweep(
    runs: Sequence[Mapping[str, NDArray[np.float64]]], labels: Sequence[str], joints: Sequence[str], out_dir: Path
) -> list[str]:
    """One overlay plot per joint: every gain row's step response against the reference."""
    files = []
    for j, name in enumerate(joints):
        fig, ax = new_figure(figsize=(8, 4))
        for arrays, label in zip(runs, labels):
            ax.plot(arrays["time"], arrays["qpos"][:, j], lw=1.1, label=f"Kp/Ki/Kd {label}")
        ref = runs[0]["target/q_ref"][:, j]
        ax.plot(runs[0]["time"], ref, "k--", lw=1.0, label="reference")
        ax.set_xlabel("time [s]")
        ax.set_ylabel(f"{name} [rad]")
        ax.set_title(f"gain sweep: joint {name} step response")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
        fig.tight_layout()
        files.append(save(fig, out_dir / f"sweep_{name}.png"))
    return files


def _show_map(ax: Any, grid: Any, cspace: Any | None = None) -> None:
    """Free space white, C-space obstacles light grey, real obstacles black; world coordinates."""
    x0, x1, y0, y1 = grid.extent_m
    img = np.ones(grid.occupied.shape)
    if cspace is not None:
        img[cspace.occupied] = 0.75
    img[grid.occupied] = 0.0
    ax.imshow(img, origin="lower", extent=(x0, x1, y0, y1), cmap="gray", vmin=0, vmax=1, interpolation="nearest")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal")


def plot_cspace(original: Any, width_m: float, out_dir: Path) -> str:
    """The lab's Task A figure: the original map, and its dilations by the 16x16 square and the r = 8 px disc."""
    fig, axes = new_figure(1, 3, figsize=(15, 5.4))
    _show_map(axes[0], original)
    axes[0].set_title("original map")
    kinds: tuple[Footprint, Footprint] = ("square", "disc")
    for ax, kind in zip(axes[1:], kinds):
        cspace = dilate(original, kind, width_m)
        _show_map(ax, original, cspace)
        mask = footprint_mask(kind, width_m, original.resolution_m)
        ax.set_title(f"C-space, {kind} mask {mask.shape[0]}x{mask.shape[1]} px")
        inset = ax.inset_axes((0.78, 0.78, 0.2, 0.2))
        inset.imshow(mask, cmap="Greys", interpolation="nearest")
        inset.set_xticks([])
        inset.set_yticks([])
    fig.tight_layout()
    return save(fig, out_dir / "cspace.png")


def plot_plan(params: Any, original: Any, plan: Any, out_dir: Path, margin: float = 0.0,
              cspace_figure: bool = True) -> list[str]:
    """The planner's figure: its samples, roadmap, trees or force field, the raw and the final path, on the
    C-space dilated by the robot and twice the safety ``margin`` [m]; with ``cspace_figure``, the planning
    lab's Task A figure too (``plot_cspace``)."""
    files = [plot_cspace(original, params.robot.width_m, out_dir)] if cspace_figure else []
    cspace = dilate(original, params.robot.footprint, params.robot.width_m + 2 * margin)
    from matplotlib.collections import LineCollection

    fig, ax = new_figure(figsize=(8, 8))
    _show_map(ax, original, cspace)
    figure = plan.figure
    if figure.roadmap is not None and figure.samples is not None:
        rm = figure.roadmap
        ax.add_collection(LineCollection(list(rm.nodes[rm.edges]), colors="tab:blue", linewidths=0.2, alpha=0.25))
        smp = figure.samples
        ax.plot(smp.rejected[:, 0], smp.rejected[:, 1], "x", color="tab:red", ms=2, alpha=0.5, label="rejected")
        ax.plot(smp.accepted[:, 0], smp.accepted[:, 1], ".", color="tab:blue", ms=3, label="accepted")
    if figure.trees is not None:
        for (pts, parent), colour in zip(figure.trees, ("tab:blue", "tab:purple")):
            has = parent >= 0
            segs = np.stack([pts[has], pts[parent[has]]], axis=1)
            ax.add_collection(LineCollection(list(segs), colors=colour, linewidths=0.8))
    if figure.potential_field is not None and figure.trajectory is not None:
        fieldmap = figure.potential_field
        x0, x1, y0, y1 = original.extent_m
        gx, gy = np.meshgrid(np.arange(x0 + 0.5, x1, 0.6), np.arange(y0 + 0.5, y1, 0.6))
        pts = np.column_stack([gx.ravel(), gy.ravel()])
        free = ~cspace.is_occupied(pts)
        forces = np.array([fieldmap.force(q) for q in pts[free]])
        unit = forces / np.maximum(np.linalg.norm(forces, axis=1, keepdims=True), 1e-12)
        ax.quiver(pts[free, 0], pts[free, 1], unit[:, 0], unit[:, 1], color="tab:gray", scale=40, width=0.002)
        traj = figure.trajectory
        ax.plot(traj[:, 0], traj[:, 1], "-", color="tab:red", lw=1.5, label="descent")
        ax.plot(traj[-1, 0], traj[-1, 1], "o", color="tab:red", ms=8, mfc="none")
    raw = figure.raw_path
    if raw is not None and len(raw) and (len(raw) != len(plan.path) or not np.allclose(raw, plan.path)):
        ax.plot(raw[:, 0], raw[:, 1], "-", color="tab:orange", lw=1.5, label="raw path")
    if len(plan.path):
        ax.plot(plan.path[:, 0], plan.path[:, 1], "-o", color="tab:green", lw=2.2, ms=3, label="path")
    if params.planner.kind == "waypoints":
        start, goal = np.array(params.query.start_m), np.array(params.query.goal_m)
        for i, points in enumerate(params.waypoints.sets, start=1):
            path = np.vstack([start, np.array(points).reshape(-1, 2), goal])
            ax.plot(path[:, 0], path[:, 1], "--o", lw=1.3, ms=4, label=f"set {i}")
    sx, sy = params.query.start_m
    gx_, gy_ = params.query.goal_m
    ax.plot(sx, sy, "s", color="black", ms=9, label="start")
    ax.plot(gx_, gy_, "*", color="gold", mec="black", ms=15, label="goal")
    length = path_length(plan.path) if len(plan.path) else None
    title = f"{params.planner.kind}" + (f": {length:.2f} m" if length else ": no path")
    ax.set_title(title)
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    files.append(save(fig, out_dir / "plan.png"))
    return files


def plot_drive(original: Any, path: NDArray[np.float64], driven: NDArray[np.float64], out_dir: Path) -> list[str]:
    """The planned path against the base's driven track in MuJoCo."""
    fig, ax = new_figure(figsize=(8, 8))
    _show_map(ax, original)
    ax.plot(path[:, 0], path[:, 1], "-o", color="tab:green", lw=2, ms=3, label="planned")
    ax.plot(driven[:, 0], driven[:, 1], "-", color="tab:red", lw=1.2, label="driven (MuJoCo)")
    ax.legend(loc="lower left")
    ax.set_title("drive: planned path and driven track")
    fig.tight_layout()
    return [save(fig, out_dir / "drive.png")]


def plot_drive_compare(original: Any, drives: Sequence[tuple[str, NDArray[np.float64]]], out_dir: Path) -> str:
    """``drive_compare.png``: every driven track on the map, labelled in the order given (fastest first)."""
    fig, ax = new_figure(figsize=(8, 8))
    _show_map(ax, original)
    import matplotlib

    colours = matplotlib.colormaps["tab10"]
    for i, (label, driven) in enumerate(drives):
        ax.plot(driven[:, 0], driven[:, 1], "-", color=colours(i % 10), lw=1.6, label=label)
    ax.legend(loc="lower left", fontsize=8)
    ax.set_title("every path driven in MuJoCo (fastest first)")
    fig.tight_layout()
    return save(fig, out_dir / "drive_compare.png")


def plot_coverage(seconds: NDArray[np.float64], region_m: Sequence[float], cell_m: float, out_dir: Path) -> str:
    """``coverage.png``: the region's cells, shaded by how long the sponge's contact patch covered each during
    the strokes; grey cells were never wiped."""
    x0, x1, y0, y1 = region_m
    fig, ax = new_figure(figsize=(5, 7))
    shown = np.ma.masked_equal(seconds, 0.0)
    img = ax.imshow(shown.T, origin="lower", extent=(x0, x1, y0, y1), cmap="viridis", aspect="equal")
    ax.set_facecolor("#d0d0d0")
    fig.colorbar(img, ax=ax, label="time under the sponge [s]")
    covered = float(np.mean(seconds > 0))
    ax.set_title(f"wiped {covered * 100:.1f} % of the region\n({cell_m * 100:g} cm cells; grey: never)")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    fig.tight_layout()
    return save(fig, out_dir / "coverage.png")


def plot_campaign(summaries: Mapping[str, Sequence[Mapping[str, Any]]], metric: str | None,
               all_metric_values: Sequence[float], out_dir: Path) -> list[str]:
    """``sweep_<key>.png`` per swept key: success rate (95 % Wilson interval) and the metric's median with its
    5th-95th percentile band against the key's values (the other keys pooled); ``sweep_seeds.png`` for a
    seeds-only sweep: the metric's distribution."""
    files = []
    for key, points in summaries.items():
        labels = [p["label"] for p in points]
        x = np.arange(len(points))
        fig, (ax1, ax2) = new_figure(2, 1, figsize=(8, 6), sharex=True)
        rate = np.array([np.nan if p["success_rate"] is None else 100 * p["success_rate"] for p in points])
        ci = np.array([[np.nan, np.nan] if p["success_rate_ci95"] is None else p["success_rate_ci95"]
                       for p in points]) * 100
        ax1.errorbar(x, rate, yerr=[rate - ci[:, 0], ci[:, 1] - rate], fmt="o-", capsize=4)
        ax1.set_ylabel("success rate [%]")
        ax1.set_ylim(-5, 105)
        ax1.grid(True, alpha=0.3)
        ax1.set_title(f"swept: {key}")
        stats = [p["metrics"].get(metric) if metric else None for p in points]
        med = np.array([s["median"] if s and "median" in s else np.nan for s in stats])
        lo = np.array([s["p5"] if s and "p5" in s else np.nan for s in stats])
        hi = np.array([s["p95"] if s and "p95" in s else np.nan for s in stats])
        ax2.fill_between(x, lo, hi, alpha=0.25, label="5th-95th percentile")
        ax2.plot(x, med, "o-", label="median")
        ax2.set_ylabel(metric or "(no metric)")
        ax2.grid(True, alpha=0.3)
        ax2.legend(loc="best")
        ax2.set_xticks(x, labels, rotation=20)
        ax2.set_xlabel(key)
        fig.tight_layout()
        safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in key)
        files.append(save(fig, out_dir / f"sweep_{safe}.png"))
    if not summaries and metric and len(all_metric_values):
        fig, ax = new_figure(figsize=(8, 4))
        ax.hist(all_metric_values, bins=min(30, max(5, len(all_metric_values) // 4)))
        ax.set_xlabel(metric)
        ax.set_ylabel("runs")
        ax.grid(True, alpha=0.3)
        fig.tight_layout()
        files.append(save(fig, out_dir / "sweep_seeds.png"))
    return files


def plot_convergence(generations: Sequence[Mapping[str, Any]], metric: str, infeasible: float,
                     out_dir: Path) -> str | None:
    """``convergence.png``: the best feasible objective after each generation of a tuning."""
    points = [(g["generation"], g["best"]) for g in generations if g["best"] < infeasible]
    if not points:
        return None
    fig, ax = new_figure(figsize=(7, 3.5))
    gens, best = zip(*points)
    ax.plot(gens, best, "o-")
    ax.set_xlabel("generation")
    ax.set_ylabel(f"best {metric}")
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return save(fig, out_dir / "convergence.png")
