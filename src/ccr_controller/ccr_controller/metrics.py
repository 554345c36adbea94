"""Table III metrics of a run: RMSE of ||e||, total variations TV_e and TV_S, saturation events.

Units: RMSE and TV_e in mm (of the error norm), TV_S in mm (of the norm of the tendon-displacement
vector S) -- the paper's TV_S values (2.46 ... 1797) are only plausible in mm for displacements
of a few mm, and its TV_e of ~22 for an error falling monotonically from ~20 mm says the same.
"""

from __future__ import annotations

import numpy as np

#: Metric keys in the order they are printed.
METRIC_KEYS = ("rmse_mm", "tv_e", "tv_s", "saturation_events", "final_error_mm")

#: Table III, simulation rows: (RMSE mm, TV_e, TV_S, Sat).
PAPER_TABLE_III: dict[str, dict[str, tuple[float, float, float, int]]] = {
    "regulation": {"adaptive": (2.03, 22.61, 2.46, 2), "baseline": (2.04, 23.28, 2.64, 2),
                   "nominal": (2.13, 125.60, 25.69, 84)},
    "tracking": {"adaptive": (0.54, 25.70, 18.64, 0), "baseline": (0.58, 7923.29, 1797.05, 32967),
                 "nominal": (1.52, 9411.96, 1707.03, 30751)},
}


def rmse(e: np.ndarray) -> float:
    """sqrt(mean ||e_k||^2) of an (N, 3) error history, in its own units."""
    e = np.asarray(e, dtype=float)
    if len(e) == 0:
        return float("nan")
    return float(np.sqrt(np.mean(np.sum(e * e, axis=1))))


def total_variation(signal: np.ndarray) -> float:
    """sum_k |y_{k+1} - y_k| of a scalar series (for vectors: of their norms)."""
    y = np.asarray(signal, dtype=float)
    if y.ndim == 2:
        y = np.linalg.norm(y, axis=1)
    if len(y) < 2:
        return 0.0
    return float(np.abs(np.diff(y)).sum())


def saturation_events(saturated: np.ndarray) -> int:
    """Transitions into the bound, per tendon, summed, of an (N, m) flag history.

    The history is taken to start from unsaturated, as the controller's counter does.
    """
    flags = np.asarray(saturated, dtype=bool)
    if flags.size == 0:
        return 0
    prev = np.vstack([np.zeros((1, flags.shape[1]), dtype=bool), flags[:-1]])
    return int(np.sum(flags & ~prev))


def run_metrics(e: np.ndarray, S: np.ndarray, saturated: np.ndarray) -> dict[str, float]:
    """The metrics of one run from (N, 3) errors [m], (N, m) displacements [m], (N, m) flags."""
    e_mm = 1e3 * np.asarray(e, dtype=float)
    return {
        "rmse_mm": rmse(e_mm),
        "tv_e": total_variation(e_mm),
        "tv_s": total_variation(1e3 * np.asarray(S, dtype=float)),
        "saturation_events": saturation_events(saturated),
        "final_error_mm": float(np.linalg.norm(e_mm[-1])) if len(e_mm) else float("nan"),
    }


def finite_or_none(obj: object) -> object:
    """The same metrics with NaN and inf as None (JSON has no such numbers; dicts recursed)."""
    if isinstance(obj, dict):
        return {k: finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, float | np.floating) and not np.isfinite(obj):
        return None
    return obj


def table_iii(scenario: str | None, rows: dict[str, dict[str, float]],
              notes: dict[str, str] | None = None) -> str:
    """Table III-style text: each row's metrics (keyed by controller mode or run label) beside
    the paper's simulation values where the scenario and the mode are the paper's."""
    paper = PAPER_TABLE_III.get(scenario or "", {})
    order = [m for m in ("adaptive", "baseline", "nominal") if m in rows]
    order += [k for k in rows if k not in order]
    width = max([10, *(len(k) for k in order)])
    head = (f"{'controller':<{width}} {'RMSE[mm]':>9} {'TV_e':>9} {'TV_S':>8} {'Sat.':>6} "
            f"{'final[mm]':>9} | {'paper RMSE':>10} {'TV_e':>8} {'TV_S':>8} {'Sat.':>6}")
    lines = [head, "-" * len(head)]
    for name in order:
        m = rows[name]
        line = (f"{name:<{width}} {m['rmse_mm']:9.3f} {m['tv_e']:9.2f} {m['tv_s']:8.3f} "
                f"{int(m['saturation_events']):6d} {m['final_error_mm']:9.3f} |")
        pr = paper.get(name)
        line += (f" {pr[0]:10.2f} {pr[1]:8.2f} {pr[2]:8.2f} {pr[3]:6d}" if pr
                 else f" {'-':>10} {'-':>8} {'-':>8} {'-':>6}")
        lines.append(line)
        if notes and name in notes:
            lines.append(f"{'':<{width}} {notes[name]}")
    lines.append("units: RMSE, TV_e and final error in mm of ||e||; TV_S in mm of ||S|| "
                 "(paper units not stated)")
    return "\n".join(lines)
