"""One Cosserat rod (soft link) of the chain: section, material, strain basis and quadrature.

Generalized coordinates of a body are [base twist coordinates (6, free base only); strain
coordinates], the strain field being xi(X) = Phi(X) q_strain + xi* (the paper's Eq. (6)) with a
Legendre basis in X/L per active mode.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.polynomial import legendre

MODE_NAMES: tuple[str, ...] = ("kx", "ky", "kz", "ex", "gy", "gz")
#: Reference strain of a straight, unstretched rod whose local x runs along the backbone.
XI_STAR = np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0])
#: Zanna collocation points of the fourth-order Magnus step.
ZANNA_C = (0.5 - np.sqrt(3.0) / 6.0, 0.5 + np.sqrt(3.0) / 6.0)


@dataclass(frozen=True)
class Section:
    """Solid circular section: area and second moments from the radius."""

    radius: float

    @property
    def area(self) -> float:
        return float(np.pi * self.radius**2)

    @property
    def inertia(self) -> float:
        """Bending second moment of area Jy = Jz = pi r^4 / 4."""
        return float(np.pi * self.radius**4 / 4.0)

    @property
    def polar(self) -> float:
        """Polar moment Jx = 2 Jy."""
        return 2.0 * self.inertia


def frozen_array(a: np.ndarray | list | tuple, dtype: type = float) -> np.ndarray:
    """A read-only copy: a chain description cannot be changed behind its packed copy."""
    out = np.array(a, dtype=dtype)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class StrainBasis:
    """Legendre strain basis: for each active mode, P_0..P_order in s = 2X/L - 1."""

    modes: tuple[str, ...]
    order: int
    length: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "modes", tuple(self.modes))
        object.__setattr__(self, "rows", frozen_array([MODE_NAMES.index(m) for m in self.modes],
                                                      dtype=int))

    @property
    def size(self) -> int:
        return len(self.modes) * (self.order + 1)

    def __call__(self, X: float) -> np.ndarray:
        """Phi(X), 6 x size, columns ordered mode by mode then by polynomial degree."""
        s = 2.0 * X / self.length - 1.0
        values = legendre.legvander(np.array([s]), self.order)[0]
        out = np.zeros((6, self.size))
        k = self.order + 1
        for i, row in enumerate(self.rows):
            out[row, i * k:(i + 1) * k] = values
        return out


@dataclass(frozen=True, eq=False)
class Body:
    """A soft link: geometry, material (Table I of the paper) and discretisation.

    Immutable (arrays read-only): variants are made with dataclasses.replace.
    """

    name: str
    length: float
    section: Section
    density: float
    youngs_modulus: float
    poisson_ratio: float
    damping: float
    basis: StrainBasis
    quadrature_points: int = 7
    free_base: bool = False
    #: world pose of the base (fixed base) or of the free base at zero base coordinates
    base_pose: np.ndarray = field(default_factory=lambda: np.eye(4))
    #: False for a free base whose initial pose is still to be taken from the joints
    seated: bool = True

    def __post_init__(self) -> None:
        def put(name: str, value: object) -> None:
            object.__setattr__(self, name, value)

        put("base_pose", frozen_array(self.base_pose))
        x, w = legendre.leggauss(self.quadrature_points)
        quad_X = 0.5 * self.length * (x + 1.0)
        put("quad_X", frozen_array(quad_X))
        put("quad_w", frozen_array(0.5 * self.length * w))
        # Kinematic nodes: base, quadrature points, tip. Magnus steps join consecutive nodes.
        nodes = np.concatenate([[0.0], quad_X, [self.length]])
        put("nodes", frozen_array(nodes))
        put("steps", frozen_array(np.diff(nodes)))
        put("phi_zanna", frozen_array([
            [self.basis(X0 + c * h) for c in ZANNA_C]
            for X0, h in zip(nodes[:-1], np.diff(nodes), strict=True)
        ]))  # (n_steps, 2, 6, n_strain)
        put("phi_quad", frozen_array([self.basis(X) for X in quad_X]))  # (N, 6, n_strain)
        put("n_base", 6 if self.free_base else 0)
        put("n_strain", self.basis.size)
        put("ndof", self.n_base + self.n_strain)

    @property
    def shear_modulus(self) -> float:
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))

    def section_moments(self) -> np.ndarray:
        """[Jx, Jy, Jz, A] of the section."""
        s = self.section
        return np.array([s.polar, s.inertia, s.inertia, s.area])

    def theta(self) -> np.ndarray:
        """theta_k = rho [Jx, Jy, Jz, A] (Eq. (25))."""
        return self.density * self.section_moments()

    def stiffness_density(self) -> np.ndarray:
        """Section stiffness diag(G Jx, E Jy, E Jz, E A, G A, G A)."""
        Jx, Jy, Jz, A = self.section_moments()
        E, G = self.youngs_modulus, self.shear_modulus
        return np.diag([G * Jx, E * Jy, E * Jz, E * A, G * A, G * A])

    def damping_density(self) -> np.ndarray:
        """Kelvin-Voigt section damping eta diag(Jx, Jy, Jz, A, A, A) (Eq. (10))."""
        Jx, Jy, Jz, A = self.section_moments()
        return self.damping * np.diag([Jx, Jy, Jz, A, A, A])

    def _generalized(self, density: np.ndarray) -> np.ndarray:
        out = np.zeros((self.ndof, self.ndof))
        block = np.einsum("i,iak,ab,ibl->kl", self.quad_w, self.phi_quad, density, self.phi_quad)
        out[self.n_base:, self.n_base:] = block
        return out

    def stiffness_matrix(self) -> np.ndarray:
        """K = int Phi^T K_ss Phi dX (constant); the free base has no stiffness."""
        return self._generalized(self.stiffness_density())

    def damping_matrix(self) -> np.ndarray:
        """D = int Phi^T D_ss Phi dX (constant)."""
        return self._generalized(self.damping_density())
