"""The tendons: each one's displacement S (the length pulled in) and its gradient dS/dq, the map
B = (dS/dq)^T of the actuated ones (tau = B u, eq. 14) and the generalized force of signed pair
tensions."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .chain import ClosedChain
from .state import ChainState

#: Strain modes under which a tendon's generalized force is exactly B u for either sign of u
#: (the tendon stays parallel to the backbone: see tendon_force).
_BENDING_MODES = frozenset({"ky", "kz"})


class TendonTerms(NamedTuple):
    """The actuated tendons at one state (chain.actuated's order)."""

    S: np.ndarray  # (m,) displacements, absolute [m]
    dS: np.ndarray  # (m, n) dS/dq = B^T  # noqa: N815 (the paper's notation)


def length_change(chain: ClosedChain, state: ChainState, tendon: int, side: float = 1.0
                  ) -> tuple[float, np.ndarray]:
    """S and dS/dq (n,) of tendon ``tendon`` (an index into chain.tendons, actuated or not)
    routed at offset side * r.

    S = -int (|v + k x r| - 1) dX for a tendon routed straight at r; the generalized force of a
    tension u is u (dS/dq)^T (virtual work). For bending-only bases the tendon stays parallel
    to the backbone and S is linear in q: S = r_t int kappa.
    """
    t = chain.tendons[tendon]
    body = chain.bodies[t.body]
    sl = chain.slices[t.body]
    q_s = state.q[sl][body.n_base:]
    S, grad = chain.backend_module.tendon_length_change(body.phi_quad, body.quad_w, q_s,
                                                        side * t.r)
    dS = np.zeros(chain.n)
    dS[sl][body.n_base:] = grad
    return S, dS


def _tendons(chain: ClosedChain, state: ChainState) -> TendonTerms:
    m = len(chain.actuated)
    S = np.zeros(m)
    dS = np.zeros((m, chain.n))
    for row, ti in enumerate(chain.actuated):
        S[row], dS[row] = length_change(chain, state, int(ti))
    return TendonTerms(S, dS)


def tendons(chain: ClosedChain, state: ChainState) -> TendonTerms:
    """The actuated tendons' displacements S and dS/dq, once per state."""
    return state.term(chain, "tendons", _tendons)


def tendon_map(chain: ClosedChain, state: ChainState) -> np.ndarray:
    """B (n x m) of the actuated tendons: tau = B u (eq. 14)."""
    return tendons(chain, state).dS.T


def tendon_force(chain: ClosedChain, state: ChainState, u: np.ndarray,
                 linear: bool = False) -> np.ndarray:
    """Generalized force of signed pair tensions u: the pulling side of each pair acts.

    A negative u pulls the antagonist at -r with |u| (for bending-only bases this equals B u);
    an unpaired tendon with u < 0 is slack. ``linear`` (force_is_linear(chain)): B u itself.
    """
    if linear:
        return tendon_map(chain, state) @ u
    u = np.asarray(u, dtype=float)
    if u.shape != (len(chain.actuated),):
        raise ValueError(f"expected {len(chain.actuated)} tensions, got shape {u.shape}")
    tau = np.zeros(chain.n)
    for ui, ti in zip(u, chain.actuated, strict=True):
        if ui < 0.0 and not chain.tendons[ti].paired:
            continue  # a lone tendon cannot push: it goes slack
        side = -1.0 if ui < 0.0 else 1.0
        tau += abs(ui) * length_change(chain, state, int(ti), side)[1]
    return tau


def force_is_linear(chain: ClosedChain) -> bool:
    """True when tendon_force(chain, state, u) == tendon_map(chain, state) @ u for every u: the
    tendons' bodies bend only (ky, kz)."""
    bodies = {chain.tendons[i].body for i in chain.actuated}
    return all(set(chain.bodies[b].basis.modes) <= _BENDING_MODES for b in bodies)
