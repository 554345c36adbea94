"""Table III metrics of a run: RMSE of ||e||, total variations TV_e and TV_S, saturation events.

Units: RMSE and TV_e in mm (of the error norm), TV_S in mm (of the norm of the tendon-displacement
vector S) -- the paper's TV_S values (2.46 ... 1797) are only plausible in mm for displacements
of a few mm, and its TV_e of ~22 for an error falling monotonically from ~20 mm says the same.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .allocation import transitions_per_sample

#: Metric keys in the order they are printed.
METRIC_KEYS = ("rmse_mm", "tail_rmse_mm", "final_error_mm", "tv_e", "tv_s", "saturation_events",
               "sat_events_first_s", "sat_events_after", "samples_at_bound", "rhoA_error_pct")

#: the tail starts here (s): what the controller can change after the start transient
TAIL_START = 2.0
#: saturation events are split at this time (s): the start transient and the rest
SATURATION_SPLIT = 1.0

#: Table III, simulation rows: (RMSE mm, TV_e, TV_S, Sat).
PAPER_TABLE_III: dict[str, dict[str, tuple[float, float, float, int]]] = {
    "regulation": {"adaptive": (2.03, 22.61, 2.46, 2), "baseline": (2.04, 23.28, 2.64, 2),
                   "nominal": (2.13, 125.60, 25.69, 84)},
    "tracking": {"adaptive": (0.54, 25.70, 18.64, 0), "baseline": (0.58, 7923.29, 1797.05, 32967),
                 "nominal": (1.52, 9411.96, 1707.03, 30751)},
}

#: Table III, experimental rows (the rig, mean ± std over five trials; no saturation count):
#: ((RMSE mm mean, std), (TV_e mean, std), (TV_S mean, std)).
PAPER_TABLE_III_EXPERIMENT: dict[str, dict[str, tuple[tuple[float, float], ...]]] = {
    "regulation": {"adaptive": ((1.98, 0.12), (72.99, 8.15), (1.55, 0.02)),
                   "baseline": ((2.10, 0.13), (91.53, 16.94), (1.80, 0.03)),
                   "nominal": ((2.33, 0.18), (265.33, 38.89), (74.73, 3.17))},
    "tracking": {"adaptive": ((2.50, 0.02), (384.17, 4.38), (19.36, 1.05)),
                 "baseline": ((3.18, 0.02), (398.87, 5.25), (20.51, 1.76)),
                 "nominal": ((2.98, 0.03), (407.33, 10.80), (21.42, 1.82))},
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


def saturation_entries(saturated: np.ndarray) -> np.ndarray:
    """Transitions into the bound of each sample of an (N, m) flag history, summed over the
    tendons (allocation.transitions_per_sample: the controller's own count, the history
    taken to start from unsaturated as the controller's counter does)."""
    flags = np.ascontiguousarray(saturated, dtype=bool)
    if flags.size == 0:
        return np.zeros(len(flags), dtype=np.int64)
    return transitions_per_sample(flags)


def saturation_events(saturated: np.ndarray) -> int:
    """Transitions into the bound, per tendon, summed, of an (N, m) flag history."""
    return int(saturation_entries(saturated).sum())


def run_metrics(e: np.ndarray, S: np.ndarray, saturated: np.ndarray,
                t: np.ndarray | None = None, theta_hat: np.ndarray | None = None,
                theta_true: np.ndarray | None = None) -> dict[str, float]:
    """The metrics of one run from (N, 3) errors [m], (N, m) displacements [m], (N, m) flags.

    With the sample times t [s]: the tail RMSE (t >= TAIL_START) and the saturation events
    before and after SATURATION_SPLIT. With the (N, p) estimates and the true parameters
    (4 per body: rho Jx, rho Jy, rho Jz, rho A): the final estimates over the truth
    (``rhoA_ratio``, ``rhoJx_ratio``, one per body), the range of theta_hat / theta_true over
    the run, and the largest final rho A error in percent. What a run cannot tell is None.
    """
    e_mm = 1e3 * np.asarray(e, dtype=float)
    flags = np.asarray(saturated, dtype=bool)
    entered = saturation_entries(flags)
    out: dict[str, object] = {
        "rmse_mm": rmse(e_mm),
        "tail_rmse_mm": None,
        "final_error_mm": float(np.linalg.norm(e_mm[-1])) if len(e_mm) else float("nan"),
        "tv_e": total_variation(e_mm),
        "tv_s": total_variation(1e3 * np.asarray(S, dtype=float)),
        "saturation_events": int(entered.sum()),
        "sat_events_first_s": None,
        "sat_events_after": None,
        "samples_at_bound": int(flags.any(axis=1).sum()) if flags.size else 0,
        "rhoA_error_pct": None,
    }
    if t is not None and len(e_mm):
        t = np.asarray(t, dtype=float)
        tail = t >= TAIL_START
        if tail.any():
            out["tail_rmse_mm"] = rmse(e_mm[tail])
        if flags.size:
            out["sat_events_first_s"] = int(entered[t < SATURATION_SPLIT].sum())
            out["sat_events_after"] = int(entered[t >= SATURATION_SPLIT].sum())
    if theta_hat is not None and theta_true is not None and len(theta_hat):
        ratio = np.asarray(theta_hat, dtype=float) / np.asarray(theta_true, dtype=float)
        out["rhoA_ratio"] = ratio[-1, 3::4].tolist()
        out["rhoJx_ratio"] = ratio[-1, 0::4].tolist()
        out["theta_ratio_min"] = float(ratio.min())
        out["theta_ratio_max"] = float(ratio.max())
        out["rhoA_error_pct"] = float(100.0 * np.max(np.abs(ratio[-1, 3::4] - 1.0)))
    return out  # type: ignore[return-value]


def finite_or_none(obj: object) -> object:
    """The same metrics with NaN and inf as None (JSON has no such numbers; dicts recursed)."""
    if isinstance(obj, dict):
        return {k: finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, float | np.floating) and not np.isfinite(obj):
        return None
    return obj


def row_order(rows: Mapping[str, object]) -> list[str]:
    """Table rows: the controllers in the paper's order, then the oracle, then other labels."""
    order = [m for m in ("adaptive", "baseline", "nominal", "oracle") if m in rows]
    return order + [k for k in rows if k not in order]


def cell(v: object, fmt: str, width: int) -> str:
    """A number right-aligned in width, or '-' for what a run cannot tell (None, NaN, a flag)."""
    if v is None or isinstance(v, bool) or (isinstance(v, float) and not np.isfinite(v)):
        return f"{'-':>{width}}"
    return f"{v:{width}{fmt}}"


def table_iii(scenario: str | None, rows: dict[str, dict[str, float]],
              notes: dict[str, str] | None = None) -> str:
    """Table III-style text: each row's metrics (keyed by controller mode or run label) beside
    the paper's simulation values where the scenario and the mode are the paper's.

    Besides the paper's four metrics: the tail RMSE (t >= TAIL_START), the final error, the
    saturation events before/after SATURATION_SPLIT, the samples with a tension at the bound
    and the largest final rho A error against the truth (where known).
    """
    paper = PAPER_TABLE_III.get(scenario or "", {})
    order = row_order(rows)
    width = max([10, *(len(k) for k in order)])
    head = (f"{'controller':<{width}} {'RMSE':>7} {'tail':>7} {'final':>7} {'TV_e':>8} "
            f"{'TV_S':>8} {'Sat.':>5} {'<1s/>1s':>9} {'@bound':>7} {'rhoA%':>6} | "
            f"{'paper RMSE':>10} {'TV_e':>8} {'TV_S':>8} {'Sat.':>6}")
    lines = [head, "-" * len(head)]

    for name in order:
        m = rows[name]
        split = (f"{int(m['sat_events_first_s'])}/{int(m['sat_events_after'])}"
                 if m.get("sat_events_first_s") is not None else "-")
        line = (f"{name:<{width}} {cell(m['rmse_mm'], '.3f', 7)} "
                f"{cell(m.get('tail_rmse_mm'), '.3f', 7)} {cell(m['final_error_mm'], '.3f', 7)} "
                f"{cell(m['tv_e'], '.2f', 8)} {cell(m['tv_s'], '.3f', 8)} "
                f"{int(m['saturation_events']):5d} {split:>9} "
                f"{int(m.get('samples_at_bound', 0)):7d} "
                f"{cell(m.get('rhoA_error_pct'), '.1f', 6)} |")
        pr = paper.get(name)
        line += (f" {pr[0]:10.2f} {pr[1]:8.2f} {pr[2]:8.2f} {pr[3]:6d}" if pr
                 else f" {'-':>10} {'-':>8} {'-':>8} {'-':>6}")
        lines.append(line)
        if notes and name in notes:
            lines.append(f"{'':<{width}} {notes[name]}")
    lines.append(f"units: RMSE (full run), tail (t >= {TAIL_START:g} s) and final error in mm of "
                 "||e||; TV_e in mm of ||e||, TV_S in mm of ||S|| (paper units not stated); "
                 f"Sat. = transitions into the tension bound, split at {SATURATION_SPLIT:g} s; "
                 "@bound = samples with a tension at the bound; rhoA% = largest final rho A "
                 "error against the true parameters")
    return "\n".join(lines)
