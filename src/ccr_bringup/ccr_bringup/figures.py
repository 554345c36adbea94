"""Figures of runs in the layout of the paper's Figs. (midpoint vs desired, error norm,
tensions, parameter estimates; repeated trials in gray with their mean) and of the rig's
recorded shapes (backbone curves at a few instants), written with
matplotlib's file backend (no display needed). Time axes count from each run's origin t0."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ccr_bringup.run_record import RunRecord
from ccr_bringup.shape_record import ShapeRecord

#: controllers side by side in one band of plot_trials' panels; more go into further bands
TRIAL_COLUMNS = 4
#: of the figure's width on each side that a title leaves free
TITLE_MARGIN = 0.02
#: in, between the figure's top edge and its title, and between the title and the panels
TITLE_GAP = 0.12


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_runs(runs: Sequence[RunRecord], path: str | Path, title: str = "") -> Path:
    """One figure comparing runs: x, y, z against x_d; ||e||; ||u||; theta_hat / theta_hat(0).
    Returns the written path (format from its suffix: .png, .pdf, .svg)."""
    return _write(runs_figure(runs, title), path, dpi=120)


def runs_figure(runs: Sequence[RunRecord], title: str = ""):
    """plot_runs' figure, laid out (the matplotlib Figure; the caller closes it)."""
    plt = _pyplot()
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
    ax[0].legend(fontsize=8, ncols=1 + len(runs) // 5)
    return _lay_out(fig, title)


def _title_lines(fig, text, title: str) -> str:
    """``title`` broken into lines that each fit the figure's width (less TITLE_MARGIN each
    side), measured by the renderer in ``text``'s font: between words, and inside a word only
    where the word alone is wider than the figure."""
    renderer = fig.canvas.get_renderer()
    room = (1.0 - 2 * TITLE_MARGIN) * fig.bbox.width

    def fits(line: str) -> bool:
        text.set_text(line)
        return text.get_window_extent(renderer).width <= room

    lines: list[str] = []
    for word in title.split():
        if lines and fits(f"{lines[-1]} {word}"):
            lines[-1] = f"{lines[-1]} {word}"
            continue
        if fits(word):
            lines.append(word)
            continue
        lines.append("")
        for ch in word:  # a word too long for a line of its own is cut where it must be
            if lines[-1] and not fits(lines[-1] + ch):
                lines.append("")
            lines[-1] += ch
    return "\n".join(lines)


def _lay_out(fig, title: str | None):
    """Give the figure its title, wrapped to fit its width, and lay the panels out below it."""
    top = 1.0
    if title:
        # hung a fixed distance from the top edge, whatever the figure's height
        text = fig.suptitle(title, y=1.0 - TITLE_GAP / fig.get_figheight(), va="top")
        text.set_text(_title_lines(fig, text, title))
        text.set_in_layout(False)  # placed here: tight_layout keeps the panels below it
        box = text.get_window_extent(fig.canvas.get_renderer())
        top = (box.y0 - TITLE_GAP * fig.dpi) / fig.bbox.height
    fig.tight_layout(rect=(0.0, 0.0, 1.0, top))
    return fig


def _write(fig, path: str | Path, dpi: int) -> Path:
    """Write and close a laid-out figure."""
    plt = _pyplot()
    path = Path(path)
    try:
        fig.savefig(path, dpi=dpi)
    finally:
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
    """The paper's Figs. 7-8 layout per controller (one column each, at most TRIAL_COLUMNS side
    by side, further controllers in bands below): the midpoint's x, y, z against the desired
    one and the error norm, every trial in gray, their mean bold."""
    return _write(trials_figure(trials, title), path, dpi=110)


def trials_figure(trials: Mapping[str, Sequence[RunRecord]], title: str = ""):
    """plot_trials' figure, laid out (the matplotlib Figure; the caller closes it)."""
    modes = [m for m, runs in trials.items() if runs]
    if not modes:
        raise ValueError("plot_trials: no runs to draw")
    plt = _pyplot()
    columns = min(len(modes), TRIAL_COLUMNS)
    bands = -(-len(modes) // columns)
    fig, axes = plt.subplots(4 * bands, columns, figsize=(3.6 * columns + 1.0, 9 * bands),
                             sharex=True, squeeze=False)
    for i, mode in enumerate(modes):
        band, col = divmod(i, columns)
        ax = axes[4 * band:4 * band + 4, col]
        runs = trials[mode]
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
            for k in range(3):
                ax[k].plot(grid, 1e3 * x_mean[:, k], "k", lw=1.8, label="mean")
                ax[k].plot(ref.t - ref.t0, 1e3 * ref.x_d[:, k], "r--", lw=0.9,
                           label="desired")
            ax[3].semilogy(grid, np.maximum(1e3 * e_mean, 1e-6), "k", lw=1.8, label="mean")
        ax[0].set_title(f"{mode} ({len(runs)} trial{'s' if len(runs) != 1 else ''})")
        ax[3].set_xlabel("t [s]")
        ax[3].xaxis.set_tick_params(labelbottom=True)  # each band's own time axis
        if col == 0:
            for k, name in enumerate(("x [mm]", "y [mm]", "z [mm]", "||e|| [mm]")):
                ax[k].set_ylabel(name)
        for a in ax:
            a.grid(True, lw=0.3)
    for i in range(len(modes), bands * columns):  # the last band's empty places
        band, col = divmod(i, columns)
        for a in axes[4 * band:4 * band + 4, col]:
            a.set_visible(False)
    axes[0, 0].legend(fontsize=8)
    return _lay_out(fig, title)


def plot_shapes(record: ShapeRecord, path: str | Path, title: str = "") -> Path:
    """The rig's backbone curves at a few instants, seen from the side (x-z) and from above
    (x-y), one shade per instant (light = late), the midpoint as a dot and the reference as a
    cross of the same shade; a third panel zooms on the midpoint seen along x (y-z) with the
    whole recorded midpoint path and reference path. Returns the written path."""
    return _write(shapes_figure(record, title), path, dpi=90)


def shapes_figure(record: ShapeRecord, title: str = ""):
    """plot_shapes' figure, laid out (the matplotlib Figure; the caller closes it)."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2),
                             gridspec_kw={"width_ratios": [1.25, 1.25, 1.0]})
    views = (("side view", 0, 2, "x [mm]", "z [mm]"), ("top view", 0, 1, "x [mm]", "y [mm]"),
             ("midpoint, seen along x", 1, 2, "y [mm]", "z [mm]"))
    snaps = record.snapshots
    t0 = snaps[0].t if snaps else 0.0
    cmap = plt.get_cmap("viridis")
    zoom = axes[2]
    if len(record.references):
        r = 1e3 * record.references
        zoom.plot(r[:, 1], r[:, 2], "k--", lw=0.8, label="reference x_d")
    m = 1e3 * record.midpoints
    zoom.plot(m[:, 1], m[:, 2], color="0.55", lw=0.8, label="midpoint x")
    for j, snap in enumerate(snaps):
        colour = cmap(0.85 * j / max(1, len(snaps) - 1))
        label = f"t = {snap.t - t0:.2f} s"
        for ax, (_, a, b, _, _) in zip(axes[:2], views, strict=False):
            for body in snap.shape.bodies:
                p = 1e3 * body.points
                ax.plot(p[:, a], p[:, b], color=colour, lw=1.6, label=label)
                label = None
                ax.plot(*(1e3 * body.tip[[a, b], 3]), "s", color=colour, ms=3)
        for ax, (_, a, b, _, _) in zip(axes, views, strict=True):
            mid = 1e3 * snap.shape.task_point
            ax.plot(mid[a], mid[b], "o", color=colour, ms=6, mec="k", mew=0.5)
            if snap.reference is not None:
                ref = 1e3 * snap.reference
                ax.plot(ref[a], ref[b], "x", color=colour, ms=9, mew=2)
    for ax, (name, _, _, xlabel, ylabel) in zip(axes, views, strict=True):
        ax.set_title(name, fontsize=10)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, lw=0.3)
    axes[0].legend(fontsize=7, loc="lower center")
    zoom.legend(fontsize=7, loc="best")
    return _lay_out(fig, title)
