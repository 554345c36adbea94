"""The part of a run's report Table III has no column for: the measured midpoint's errors beside
the simulated plant's true midpoint's (marker noise sets the measured one's floor), and the
final estimates against the true parameters (the simulated plant's: its inertia scale x the
system's nominal ones). No ROS here."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ccr_controller.metrics import TAIL_START, cell, row_order


def true_parameters(inertia_scale: float | None, width: int = 0) -> np.ndarray | None:
    """The simulated plant's true parameters: inertia_scale x the default system's nominal ones
    (the sim's rule, ccr_sim.simulation), None when the scale is unknown. width: the runs'
    number of estimates (0: unchecked); ValueError when the system has another number."""
    if inertia_scale is None:
        return None
    from ccr_model.config import default_system_path, load_system

    theta = inertia_scale * load_system(default_system_path()).theta_nominal
    if width and theta.shape != (width,):
        raise ValueError(f"the runs estimate {width} parameters, the default system "
                         f"({default_system_path()}) has {theta.shape[0]}")
    return theta


def _ratios(v: object) -> str:
    if not isinstance(v, list | tuple) or not v:
        return "-"
    return "/".join(f"{x:.3f}" for x in v)


def truth_table(rows: Mapping[str, Mapping[str, object]]) -> str:
    """Per run: RMSE, tail RMSE and final error of the measured and of the true midpoint (mm),
    the final rho A and rho Jx estimates over their true values per body, and the range of
    theta_hat / theta_true over the run. '-' where the run cannot tell (no plant state, or
    unknown true parameters)."""
    order = row_order(rows)
    width = max([10, *(len(k) for k in order)])
    head = (f"{'controller':<{width}} {'RMSE':>7} {'true':>7} {'tail':>7} {'true':>7} "
            f"{'final':>7} {'true':>7} | {'rhoA/true per body':>20} {'rhoJx/true per body':>20} "
            f"{'theta/true range':>16}")
    lines = [head, "-" * len(head)]
    for name in order:
        m = rows[name]
        lo, hi = m.get("theta_ratio_min"), m.get("theta_ratio_max")
        span = f"{lo:.3f}..{hi:.3f}" if isinstance(lo, float) and isinstance(hi, float) else "-"
        lines.append(
            f"{name:<{width}} {cell(m.get('rmse_mm'), '.3f', 7)} "
            f"{cell(m.get('true_rmse_mm'), '.3f', 7)} {cell(m.get('tail_rmse_mm'), '.3f', 7)} "
            f"{cell(m.get('true_tail_rmse_mm'), '.3f', 7)} "
            f"{cell(m.get('final_error_mm'), '.3f', 7)} "
            f"{cell(m.get('true_final_error_mm'), '.3f', 7)} | "
            f"{_ratios(m.get('rhoA_ratio')):>20} {_ratios(m.get('rhoJx_ratio')):>20} "
            f"{span:>16}")
    lines.append(f"mm; each pair: the measured midpoint's error (the controller's e), then the "
                 f"simulated plant's true midpoint's (/ccr/plant_state); tail: t >= "
                 f"{TAIL_START:g} s from the controller's first update; estimates over the "
                 "true parameters at the run's end (1 = exact)")
    return "\n".join(lines)
