"""Tension allocation, clipping, saturation counting, Table III metrics and gain parsing."""

from __future__ import annotations

import numpy as np
import pytest

from ccr_controller.allocation import TensionAllocator
from ccr_controller.gains import GainError, Gains, gain_matrix
from ccr_controller.kernel import allocate, clip_tensions
from ccr_controller.metrics import rmse, run_metrics, saturation_events, total_variation


def test_least_squares_of_projected_map_by_hand() -> None:
    # 3 equations, 2 tensions: P B = [[1, 0], [0, 2], [0, 0]] (third row projected out)
    PB = np.array([[1.0, 0.0], [0.0, 2.0], [0.0, 0.0]])
    tau_p = np.array([3.0, -4.0, 7.0])  # the third component is unreachable
    _, u, saturated = allocate(PB, tau_p, 20.0, 1e-10)
    assert u == pytest.approx([3.0, -2.0], abs=1e-14)
    assert not saturated.any()
    # a coupled overdetermined case: normal equations by hand
    PB = np.array([[1.0, 1.0], [1.0, -1.0], [2.0, 0.0]])
    tau_p = np.array([1.0, 2.0, 3.0])
    # normal equations: PB^T PB = diag(6, 2), PB^T tau = (9, -1)  =>  u = (1.5, -0.5)
    assert allocate(PB, tau_p, 20.0, 1e-10)[1] == pytest.approx([1.5, -0.5], abs=1e-14)


def test_clipping_and_saturation_flags() -> None:
    a = TensionAllocator(3, bound=20.0)
    u_raw = np.array([25.0, -20.0, 19.999])
    out = a.record(u_raw, *clip_tensions(u_raw, a.bound))
    assert out.u == pytest.approx([20.0, -20.0, 19.999])
    assert out.u_raw == pytest.approx([25.0, -20.0, 19.999])
    assert out.saturated.tolist() == [True, True, False]  # at the bound counts as saturated
    assert a.events == 2


def test_saturation_events_count_transitions_into_the_bound() -> None:
    a = TensionAllocator(2, bound=1.0)
    seq = [(0.5, 0.0), (2.0, 0.0), (3.0, 0.0), (0.1, -5.0), (2.0, -5.0), (0.0, 0.0), (0.0, 1.0)]
    counts = []
    for u in seq:
        u_raw = np.array(u)
        a.record(u_raw, *clip_tensions(u_raw, a.bound))
        counts.append(a.events)
    # tendon 0 enters at steps 1 and 4; tendon 1 at steps 3 and 6 (staying saturated is one)
    assert counts == [0, 1, 1, 2, 3, 3, 4]
    assert a.events_per_tendon.tolist() == [2, 2]
    flags = np.abs(np.array(seq)) >= 1.0
    assert saturation_events(flags) == 4  # the offline metric agrees with the counter
    a.reset()
    assert a.events == 0


def test_allocator_rejects_a_bad_bound() -> None:
    for bound in (0.0, -1.0, float("inf"), float("nan")):
        with pytest.raises(ValueError, match="tension bound"):
            TensionAllocator(3, bound)


def test_metrics_by_hand() -> None:
    e = np.array([[0.003, 0.004, 0.0], [0.0, 0.0, 0.001], [0.0, 0.002, 0.0]])  # norms 5, 1, 2 mm
    assert rmse(1e3 * e) == pytest.approx(np.sqrt((25 + 1 + 4) / 3))
    assert total_variation(1e3 * e) == pytest.approx(4.0 + 1.0)
    assert total_variation([1.0, 3.0, 2.0, 2.0]) == pytest.approx(3.0)
    S = np.array([[0.0, 0.0, 0.0], [0.0, 0.0003, 0.0004], [0.0, 0.0, 0.0001]])  # 0, 0.5, 0.1 mm
    sat = np.array([[False] * 3, [True, False, False], [True, True, False]])
    m = run_metrics(e, S, sat)
    assert m["rmse_mm"] == pytest.approx(np.sqrt(10.0))
    assert m["tv_e"] == pytest.approx(5.0)
    assert m["tv_s"] == pytest.approx(0.5 + 0.4)
    assert m["saturation_events"] == 2
    assert m["final_error_mm"] == pytest.approx(2.0)


def test_gain_forms_and_errors() -> None:
    assert gain_matrix(2.0, 3, "lambda") == pytest.approx(2.0 * np.eye(3))
    assert gain_matrix([1, 2, 3], 3, "lambda") == pytest.approx(np.diag([1.0, 2.0, 3.0]))
    full = [2.0, 1.0, 0.0, 1.0, 2.0, 0.0, 0.0, 0.0, 1.0]
    assert gain_matrix(full, 3, "lambda") == pytest.approx(np.reshape(full, (3, 3)))
    assert gain_matrix(np.reshape(full, (3, 3)).tolist(), 3, "x")[0, 1] == 1.0
    cases = [([1, 2], "got shape (2,)"), ([1, 0, 0, 0], "got shape (4,)"),
             ([1, -1, 1], "positive definite"), ([1, 2, 0, 0, 1, 0, 0, 0, 1], "symmetric"),
             ([1, float("nan"), 1], "finite"), ("abc", "expected numbers")]
    for value, text in cases:
        with pytest.raises(GainError) as info:
            gain_matrix(value, 3, "lambda")
        assert info.value.gain == "lambda" and str(info.value).startswith("gain 'lambda'")
        assert text in str(info.value), str(info.value)
    g = Gains.make([1, 2, 3], 0.07, 1e-4, 16, 12)
    assert g.Ks.shape == (16, 16) and g.Gamma.shape == (12, 12)
    with pytest.raises(GainError, match="'ks'"):
        g.check(17, 12)
