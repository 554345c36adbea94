"""Repeated trials of one controller: mean and spread of each metric, and the Table III text of
the means beside the paper's experimental rows (mean ± std over five trials). No ROS here.

The spread is the sample standard deviation (ddof = 1: the trials are a sample of the noise
seeds), None for a single trial; a metric a trial could not tell (None, NaN) is left out of
that metric's statistics, and ``n`` counts the trials that told it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ccr_controller.metrics import PAPER_TABLE_III_EXPERIMENT, TAIL_START, row_order


@dataclass(frozen=True)
class Spread:
    """One metric over the trials."""

    mean: float
    std: float | None  # None: fewer than two trials told it
    n: int

    def as_dict(self) -> dict[str, float | int | None]:
        return {"mean": self.mean, "std": self.std, "n": self.n}


def _scalar(v: object) -> float | None:
    if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating):
        return None
    x = float(v)
    return x if math.isfinite(x) else None


def aggregate(trials: Sequence[Mapping[str, object]]) -> dict[str, Spread]:
    """Mean and sample std of every scalar metric of the trials' metric dicts (lists, such as
    the per-body ratios, are summarised element-wise under ``<key>[i]``)."""
    values: dict[str, list[float]] = {}
    order: list[str] = []

    def add(key: str, v: object) -> None:
        if key not in values:
            values[key] = []
            order.append(key)
        x = _scalar(v)
        if x is not None:
            values[key].append(x)

    for m in trials:
        for key, v in m.items():
            if isinstance(v, list | tuple):
                for i, item in enumerate(v):
                    add(f"{key}[{i}]", item)
            else:
                add(key, v)
    out: dict[str, Spread] = {}
    for key in order:
        xs = values[key]
        if not xs:
            continue
        a = np.asarray(xs)
        out[key] = Spread(float(a.mean()), float(a.std(ddof=1)) if len(a) > 1 else None, len(a))
    return out


def _pm(s: Spread | None, fmt: str, w: int) -> str:
    if s is None:
        return f"{'-':>{w}}"
    text = f"{s.mean:{fmt}}" + ("" if s.std is None else f" ± {s.std:{fmt}}")
    return f"{text:>{w}}"


#: (metric key, column head, format, width) of the trials table
_COLUMNS = (("rmse_mm", "RMSE", ".3f", 15), ("tail_rmse_mm", "tail", ".3f", 15),
            ("true_tail_rmse_mm", "true tail", ".3f", 15), ("tv_e", "TV_e", ".2f", 17),
            ("tv_s", "TV_S", ".3f", 15), ("saturation_events", "Sat.", ".1f", 12),
            ("rhoA_error_pct", "rhoA%", ".1f", 12))


def trials_table(scenario: str | None, stats: Mapping[str, Mapping[str, Spread]]) -> str:
    """Per controller, each metric's mean ± std over its trials, beside the paper's experimental
    rows of Table III (the rig: mean ± std of five trials; RMSE, TV_e, TV_S)."""
    paper = PAPER_TABLE_III_EXPERIMENT.get(scenario or "", {})
    order = row_order(stats)
    width = max([10, *(len(k) for k in order)])
    head = (f"{'controller':<{width}} {'n':>2} "
            + " ".join(f"{h:>{w}}" for _, h, _, w in _COLUMNS)
            + f" | {'paper exp. RMSE':>15} {'TV_e':>16} {'TV_S':>13}")
    lines = [head, "-" * len(head)]
    for name in order:
        st = stats[name]
        n = max((s.n for s in st.values()), default=0)
        line = (f"{name:<{width}} {n:>2} "
                + " ".join(_pm(st.get(k), f, w) for k, _, f, w in _COLUMNS) + " |")
        pr = paper.get(name)
        if pr:
            line += "".join(f" {f'{m:.2f} ± {s:.2f}':>{w}}"
                            for (m, s), w in zip(pr, (15, 16, 13), strict=True))
        else:
            line += f" {'-':>15} {'-':>16} {'-':>13}"
        lines.append(line)
    lines.append(f"mean ± sample std over n trials (marker-noise seeds); units as Table III; tail "
                 f"= t >= {TAIL_START:g} s of the measured midpoint's error, true tail = of the "
                 "simulated plant's true midpoint; the paper's rows are the rig's")
    return "\n".join(lines)


def trial_seeds(first: int, trials: int) -> list[int]:
    """The marker-noise seeds of `trials` trials: first, first + 1, ..."""
    if trials < 1:
        raise ValueError(f"trials: expected at least 1, got {trials}")
    return [first + i for i in range(trials)]
