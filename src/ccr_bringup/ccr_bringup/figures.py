"""Figures of runs in the layout of the paper's Figs. (midpoint vs desired, error norm,
tensions, parameter estimates), written with matplotlib's file backend (no display needed)."""

from __future__ import annotations

from collections.abc import Sequence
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
        line = None
        for k, name in enumerate("xyz"):
            (line,) = ax[k].plot(run.t, 1e3 * run.x[:, k], lw=1.0,
                                 color=None if line is None else line.get_color(),
                                 label=run.label)
            ax[k].set_ylabel(f"{name} [mm]")
        colour = line.get_color() if line is not None else None
        ax[3].semilogy(run.t, np.maximum(1e3 * np.linalg.norm(run.e, axis=1), 1e-6), lw=1.0,
                       color=colour, label=run.label)
        ax[4].plot(run.t, np.linalg.norm(run.u, axis=1), lw=1.0, color=colour, label=run.label)
        if run.theta_hat.size:
            ref = np.where(run.theta_hat[0] != 0.0, run.theta_hat[0], 1.0)
            ratio = run.theta_hat / ref
            ax[5].plot(run.t, ratio, lw=0.8, color=colour)
    if runs:
        for k in range(3):
            ax[k].plot(runs[0].t, 1e3 * runs[0].x_d[:, k], "k--", lw=0.8, label="desired")
    ax[3].set_ylabel("||e|| [mm]")
    ax[4].set_ylabel("||u|| [N]")
    ax[5].set_ylabel("theta_hat / theta_hat(0)")
    for a in axes[-1]:
        a.set_xlabel("t [s]")
    for a in ax:
        a.grid(True, lw=0.3)
    ax[0].legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
