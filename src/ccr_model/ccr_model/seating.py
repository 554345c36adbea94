"""Free bases seated on the frames they are joined to: the initial pose a system file may leave
out (config.system_from_dict)."""

from __future__ import annotations

import dataclasses

import numpy as np

from . import se3
from .chain import ClosedChain
from .state import ChainState


class UnseatedBaseError(ValueError):
    """A free base has no initial pose and no joint to seat it on."""

    def __init__(self, body: int, message: str) -> None:
        super().__init__(message)
        self.body = body


def seat_free_bases(chain: ClosedChain) -> ClosedChain:
    """The chain with every free base without an initial pose given the pose of the frame it is
    joined to (a new chain: ClosedChain is immutable).

    The partner is evaluated in the reference (q = 0) configuration, so the assembled chain starts
    with that loop closed; other loops are closed by the statics' assembly continuation.
    """
    q0 = np.zeros(chain.n)
    for _ in range(len(chain.bodies)):
        pending = [i for i, b in enumerate(chain.bodies) if not b.seated]
        if not pending:
            return chain
        kin = ChainState(chain, q0)
        for joint in chain.joints:
            sides = [(joint.a, joint.b), (joint.b, joint.a)]
            for mine, other in sides:
                if mine is None or mine.end != "base" or chain.bodies[mine.body].seated:
                    continue
                if other is not None and not chain.bodies[other.body].seated:
                    continue
                g_other = (joint.world_pose if other is None
                           else kin.end_state(other).g)
                # g_b = g_a g_off: solve for the unseated side
                if mine is joint.b:
                    g_mine = g_other @ joint.offset
                else:
                    g_mine = g_other @ se3.inv(joint.offset)
                bodies = list(chain.bodies)
                bodies[mine.body] = dataclasses.replace(bodies[mine.body], base_pose=g_mine,
                                                        seated=True)
                chain = chain.replace(bodies=bodies)
                kin = ChainState(chain, q0)
    for i, b in enumerate(chain.bodies):
        if not b.seated:
            raise UnseatedBaseError(i, f"free body '{b.name}' has no initial_pose and its base "
                                    "is not joined to a fixed body or the world")
    return chain
