"""The figures lay out for any number of controllers and trials: the title, however long,
fits inside the figure (the renderer's extent of the text) and above every panel."""

from __future__ import annotations

import numpy as np
import pytest

from ccr_bringup.figures import runs_figure, trials_figure
from ccr_bringup.run_record import RunRecord

#: the title ccr-experiment gives a study of repeated trials
TITLE = "regulation (sim_rig graph), 3 trials: gray each, black the mean"
MODES = ("adaptive", "nominal", "baseline", "oracle", "paper", "frozen")


def _run(mode: str, seed: int, n: int = 50) -> RunRecord:
    rng = np.random.default_rng(seed)
    t = 0.04 * np.arange(n)
    x_d = np.tile([0.31, 0.02, 0.33], (n, 1))
    e = np.outer(np.exp(-t), [0.02, 0.0, 0.0]) + rng.normal(scale=1e-4, size=(n, 3))
    return RunRecord(f"{mode} {seed}", t=t, x=x_d - e, x_d=x_d, e=e, u=np.ones((n, 3)),
                     S=np.zeros((n, 3)), saturated=np.zeros((n, 3), dtype=bool),
                     theta_hat=np.ones((n, 4)), V=np.full(n, np.nan), mode=mode)


def assert_title_fits(fig) -> None:
    renderer = fig.canvas.get_renderer()
    title = fig._suptitle
    assert title is not None and title.get_text()
    box = title.get_window_extent(renderer)
    page = fig.bbox
    assert page.x0 <= box.x0 and box.x1 <= page.x1, (box, page)
    assert page.y0 <= box.y0 and box.y1 <= page.y1, (box, page)
    for ax in fig.axes:
        if ax.get_visible():
            panel = ax.get_tightbbox(renderer)
            assert panel.y1 <= box.y0, (ax.get_title(), panel, box)  # no panel under it
            assert page.x0 <= panel.x0 and panel.x1 <= page.x1 + 1.0, (ax.get_title(), panel)


@pytest.mark.parametrize("controllers", [1, 3, 5])
@pytest.mark.parametrize("trials", [1, 3])
def test_the_trials_figure_fits_its_title(controllers: int, trials: int) -> None:
    import matplotlib.pyplot as plt

    runs = {m: [_run(m, s) for s in range(trials)] for m in MODES[:controllers]}
    fig = trials_figure(runs, TITLE)
    try:
        assert_title_fits(fig)
        shown = [a for a in fig.axes if a.get_visible()]
        assert len(shown) == 4 * controllers
        assert {a.get_title() for a in shown if a.get_title()} == {
            f"{m} ({trials} trial{'s' if trials != 1 else ''})" for m in runs}
    finally:
        plt.close(fig)


def test_a_title_longer_than_any_figure_is_wrapped_and_still_fits() -> None:
    import matplotlib.pyplot as plt

    long = " ".join([TITLE] * 4)
    for fig in (trials_figure({"adaptive": [_run("adaptive", 0)]}, long),
                runs_figure([_run(m, i) for i, m in enumerate(MODES)], long),
                trials_figure({"adaptive": [_run("adaptive", 0)]}, "x" * 300)):
        try:
            assert_title_fits(fig)
        finally:
            plt.close(fig)
