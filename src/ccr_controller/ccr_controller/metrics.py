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
