"""Shared fixtures of the ccr_model tests: the paper's rig, its equilibrium, small test systems."""

from __future__ import annotations

import copy
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from ccr_model.chain import BACKENDS, ClosedChain
from ccr_model.config import load_system, system_from_dict
from ccr_model.statics import Equilibrium, solve_equilibrium

RIG_YAML = Path(__file__).resolve().parents[1] / "config" / "ccr_two_arm.yaml"


def beam(name: str = "beam", length: float = 1.0, radius: float = 0.01, density: float = 7800.0,
         youngs_modulus: float = 200e9, modes: tuple[str, ...] = ("ky",), order: int = 2,
         base: Any = None, quadrature_points: int = 7, damping: float = 0.0) -> dict:
    """One body of a system YAML mapping; the default base is the world origin, local x = +x."""
    return {
        "name": name, "length": length, "radius": radius, "density": density,
        "youngs_modulus": youngs_modulus, "poisson_ratio": 0.3, "damping": damping,
        "strain": {"modes": list(modes), "order": order},
        "quadrature_points": quadrature_points,
        "base": ({"position": [0.0, 0.0, 0.0], "rotation_rpy": [0.0, 0.0, 0.0]}
                 if base is None else base),
    }


def clamped_clamped_system(L: float, gravity: float, order: int = 2) -> dict:
    """Two halves: 'left' fixed at the wall x = 0 along +x, 'right' on a free base seated on the
    left's tip, the right's tip clamped to the world at x = L."""
    modes = ("kx", "ky", "kz", "ex")  # enough for a full-rank A at both joints
    return {
        "gravity": [0.0, 0.0, -gravity],
        "bodies": [beam("left", length=L / 2, modes=modes, order=order),
                   beam("right", length=L / 2, modes=modes, order=order, base="free")],
        "joints": [
            {"type": "fixed", "a": "left:tip", "b": "right:base"},
            {"type": "fixed", "a": "right:tip", "b": "world", "position": [L, 0.0, 0.0],
             "rotation_rpy": [0.0, 0.0, 0.0]},
        ],
        "task_point": {"body": "right", "X": 0.0},
    }


@pytest.fixture(scope="session")
def rig_path() -> Path:
    return RIG_YAML


@pytest.fixture(scope="session")
def rig_dict() -> dict:
    """The parsed rig YAML (tests deep-copy it before changing it)."""
    return yaml.safe_load(RIG_YAML.read_text())


@pytest.fixture(scope="session")
def rig() -> ClosedChain:
    return load_system(RIG_YAML)


@pytest.fixture(scope="session")
def rig_eq(rig: ClosedChain) -> Equilibrium:
    """Zero-tension equilibrium of the rig from the default (continuation) start."""
    return solve_equilibrium(rig)


@pytest.fixture
def make_beam() -> Callable[..., dict]:
    return beam


@pytest.fixture
def clamped_clamped() -> Callable[..., dict]:
    return clamped_clamped_system


@pytest.fixture
def chain_from() -> Callable[..., ClosedChain]:
    """system_from_dict on a deep copy, optionally forcing a backend ('fast' or 'reference')."""

    def _make(data: dict, backend: str | None = None, source: str = "<test>") -> ClosedChain:
        chain = system_from_dict(copy.deepcopy(data), source)
        return chain if backend is None else chain.with_backend(backend)

    return _make


@pytest.fixture(params=BACKENDS)  # the identity tests run on both
def backend(request: pytest.FixtureRequest) -> str:
    return request.param


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20240613)
