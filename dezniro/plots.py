"""PNG plots where a person would rather look than read (the lab's rqt_plot captures)."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless; must precede pyplot
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from numpy.typing import NDArray  # noqa: E402


def save(fig: plt.Figure, path: Path) -> str:
    """Write a figure atomically (temp file, then rename) and close it; returns the file name."""
    tmp = path.with_name(f".{path.stem}.partial{path.suffix}")
    fig.savefig(tmp, dpi=100)
    plt.close(fig)
    os.replace(tmp, path)
    return path.name


def plot_arm_run(arrays: Mapping[str, NDArray[np.float64]], joints: Sequence[str], out_dir: Path) -> list[str]:
    """Joint error over time, one panel per joint, and the end-effector error against its target."""
    t = arrays["time"]
    err = arrays["target/q_ref"] - arrays["qpos"]
    fig, axes = plt.subplots(len(joints), 1, figsize=(8, 2.2 * len(joints)), sharex=True)
    for ax, j, name in zip(np.atleast_1d(axes), range(len(joints)), joints):
        ax.plot(t, err[:, j], lw=1.2)
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_ylabel(f"{name} error [rad]")
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[-1].set_xlabel("time [s]")
    fig.suptitle("joint error (reference − measured)")
    fig.tight_layout()
    files = [save(fig, out_dir / "joint_error.png")]

    fig, ax = plt.subplots(figsize=(8, 3))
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


def plot_sweep(
    runs: Sequence[Mapping[str, NDArray[np.float64]]], labels: Sequence[str], joints: Sequence[str], out_dir: Path
) -> list[str]:
    """One overlay plot per joint: every gain row's step response against the reference."""
    files = []
    for j, name in enumerate(joints):
        fig, ax = plt.subplots(figsize=(8, 4))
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
