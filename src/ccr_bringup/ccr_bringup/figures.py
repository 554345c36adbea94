"""Figures of runs in the layout of the paper's Figs. (midpoint vs desired, error norm,
tensions, parameter estimates; repeated trials in gray with their mean), written with
matplotlib's file backend (no display needed). Time axes count from each run's origin t0."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ccr_bringup.run_record import RunRecord


def plot_runs(runs: Sequence[RunRecord], path: str | Path, title: str = "") -> Path:
    """One figure comparing runs: x, y, z against x_d; ||e||; ||u||; theta_hat / theta_hat(0).
    Returns the written path (format from its suffix: .png, .pdf, .svg)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 2, figsize=(11, 9), sharex=True)
    ax = axes.ravel()
    for run in runs:
        tr = run.t - run.t0
        line = None
        for k, name in enumerate("xyz"):
            (line,) = ax[k].plot(tr, 1e3 * run.x[:, k], lw=1.0,
                                 color=None if line is None else line.get_color(),
                                 label=run.label)
            ax[k].set_ylabel(f"{name} [mm]")
        colour = line.get_color() if line is not None else None
        ax[3].semilogy(tr, np.maximum(1e3 * np.linalg.norm(run.e, axis=1), 1e-6), lw=1.0,
                       color=colour, label=run.label)
        ax[4].plot(tr, np.linalg.norm(run.u, axis=1), lw=1.0, color=colour, label=run.label)
        if run.theta_hat.size:
            ref = np.where(run.theta_hat[0] != 0.0, run.theta_hat[0], 1.0)
            ratio = run.theta_hat / ref
            ax[5].plot(tr, ratio, lw=0.8, color=colour)
    if runs:
        for k in range(3):
            ax[k].plot(runs[0].t - runs[0].t0, 1e3 * runs[0].x_d[:, k], "k--", lw=0.8,
                       label="desired")
    ax[3].set_ylabel("||e|| [mm]")
    ax[4].set_ylabel("||u|| [N]")
    ax[5].set_ylabel("theta_hat / theta_hat(0)")
    for a in axes[-1]:
        a.set_xlabel("t [s]")
    for a in ax:
        a.grid(True, lw=0.3)
    ax[0].legend(fontsize=8)
    return _save(fig, path, title, dpi=120)


def _save(fig, path: str | Path, title: str | None, dpi: int) -> Path:
    """Title, lay out, write and close a figure."""
    import matplotlib.pyplot as plt

    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def common_grid(runs: Sequence[RunRecord]) -> np.ndarray:
    """Times from each run's origin (t - t0) that every run covers, at the median update
    period of the runs: where the trials' mean is taken (empty if a run has under 2 samples)."""
    if not runs or any(len(r.t) < 2 for r in runs):
        return np.zeros(0)
    spans = [(r.t[0] - r.t0, r.t[-1] - r.t0) for r in runs]
    start, stop = max(s for s, _ in spans), min(e for _, e in spans)
    period = float(np.median(np.concatenate([np.diff(r.t) for r in runs])))
    if stop <= start or not period > 0.0:
        return np.zeros(0)
    # (a span of whole periods must keep its last sample despite rounding)
    return start + period * np.arange(int(np.floor((stop - start) / period + 1e-9)) + 1)


def trial_mean(runs: Sequence[RunRecord], grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The trials' mean midpoint (G, 3) and mean error norm (G,) on the grid (each run linearly
    interpolated at grid + t0)."""
    x = np.mean([[np.interp(grid, r.t - r.t0, r.x[:, k]) for k in range(3)] for r in runs],
                axis=0).T
    e = np.mean([np.interp(grid, r.t - r.t0, np.linalg.norm(r.e, axis=1)) for r in runs], axis=0)
    return x, e


def plot_trials(trials: Mapping[str, Sequence[RunRecord]], path: str | Path,
                title: str = "") -> Path:
    """The paper's Figs. 7-8 layout per controller (one column each): the midpoint's x, y, z
    against the desired one and the error norm, every trial in gray, their mean bold."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    modes = [m for m, runs in trials.items() if runs]
    if not modes:
        raise ValueError("plot_trials: no runs to draw")
    fig, axes = plt.subplots(4, len(modes), figsize=(3.6 * len(modes) + 1.0, 9), sharex=True,
                             squeeze=False)
    for col, mode in enumerate(modes):
        runs = trials[mode]
        ax = axes[:, col]
        for r in runs:
            tr = r.t - r.t0
            for k in range(3):
                ax[k].plot(tr, 1e3 * r.x[:, k], color="0.7", lw=0.7)
            ax[3].semilogy(tr, np.maximum(1e3 * np.linalg.norm(r.e, axis=1), 1e-6),
                           color="0.7", lw=0.7)
        grid = common_grid(runs)
        if len(grid):
            x_mean, e_mean = trial_mean(runs, grid)
            ref = runs[0]
            for k, name in enumerate("xyz"):
                ax[k].plot(grid, 1e3 * x_mean[:, k], "k", lw=1.8, label="mean")
                ax[k].plot(ref.t - ref.t0, 1e3 * ref.x_d[:, k], "r--", lw=0.9,
                           label="desired")
                if col == 0:
                    ax[k].set_ylabel(f"{name} [mm]")
            ax[3].semilogy(grid, np.maximum(1e3 * e_mean, 1e-6), "k", lw=1.8, label="mean")
        ax[0].set_title(f"{mode} ({len(runs)} trial{'s' if len(runs) != 1 else ''})")
        ax[3].set_xlabel("t [s]")
        for a in ax:
            a.grid(True, lw=0.3)
    axes[3, 0].set_ylabel("||e|| [mm]")
    axes[0, 0].legend(fontsize=8)
    return _save(fig, path, title, dpi=110)
