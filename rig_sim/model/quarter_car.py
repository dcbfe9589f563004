"""Classic linear 2-DOF quarter car (paper Section 3.4, Fig. 9), the reference for the geometry model.

State x = [zs, zs_dot, zu, zu_dot] [m, m/s], input zr [m]:

    ms zs'' = -k (zs - zu) - c (zs' - zu')
    mu zu'' =  k (zs - zu) + c (zs' - zu') - kt (zu - zr)

For the front corner the wheel rate and damping are the strut's, referred to the wheel through the geometry's
static motion ratio MR = |dl/dzu| = |l'(0)| / (C cos(theta0)): k = ks MR^2, c = cs MR^2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rig_sim.errors import ParameterError, one_of
from rig_sim.model.corner import MacphersonCorner
from rig_sim.model.params import CornerParams, LinearCornerParams


@dataclass(frozen=True)
class QuarterCar:
    """Linear quarter car: ``ms``, ``mu`` [kg], wheel rate ``k`` [N/m], wheel damping ``c`` [N s/m], ``kt`` [N/m]."""

    ms: float
    mu: float
    k: float
    c: float
    kt: float

    n_states = 4
    state_names = ("zs", "zs_dot", "zu", "zu_dot")

    def __post_init__(self) -> None:
        LinearCornerParams(self.ms, self.mu, self.k, self.c, self.kt).validate()

    @classmethod
    def from_corner(cls, corner: MacphersonCorner | CornerParams) -> QuarterCar:
        """Equivalent quarter car of a geometry corner: wheel rate ks MR^2, wheel damping cs MR^2."""
        if isinstance(corner, CornerParams):
            corner = MacphersonCorner(corner)
        if corner.batch_size:
            raise ParameterError("corner", "batch", "a scalar MacphersonCorner")
        return cls(corner.ms, corner.mu, float(corner.wheel_rate), float(corner.wheel_damping), corner.kt)

    @classmethod
    def from_linear(cls, p: LinearCornerParams) -> QuarterCar:
        """Quarter car of a linear (rear) corner."""
        return cls(p.ms, p.mu, p.ks, p.cs, p.kt)

    def linearise(self) -> tuple[np.ndarray, np.ndarray]:
        """(A (4, 4), B (4,)) of xdot = A x + B zr (the model is linear)."""
        ms, mu, k, c, kt = self.ms, self.mu, self.k, self.c, self.kt
        A = np.array([
            [0.0, 1.0, 0.0, 0.0],
            [-k / ms, -c / ms, k / ms, c / ms],
            [0.0, 0.0, 0.0, 1.0],
            [k / mu, c / mu, -(k + kt) / mu, -c / mu],
        ])
        B = np.array([0.0, 0.0, 0.0, kt / mu])
        return A, B

    def derivatives(self, x: np.ndarray, zr: float | np.ndarray = 0.0) -> np.ndarray:
        """xdot for x of shape (4,) or (4, N)."""
        A, B = self.linearise()
        x = np.asarray(x, dtype=float)
        return A @ x + (np.multiply.outer(B, zr) if np.ndim(zr) else B * zr)

    def output_matrix(self, names: tuple[str, ...] = ("zs", "zs_ddot", "zu", "d")) -> tuple:
        """(Cy, Dy) of y = Cy x + Dy zr for outputs among zs, zu, d, v, zs_ddot, zu_ddot, tyre_force."""
        A, B = self.linearise()
        rows = {
            "zs": (np.array([1.0, 0, 0, 0]), 0.0),
            "zu": (np.array([0, 0, 1.0, 0]), 0.0),
            "d": (np.array([1.0, 0, -1.0, 0]), 0.0),
            "v": (np.array([0, 1.0, 0, -1.0]), 0.0),
            "zs_ddot": (A[1], B[1]),
            "zu_ddot": (A[3], B[3]),
            "tyre_force": (np.array([0, 0, -self.kt, 0]), self.kt),
        }
        try:
            return np.array([rows[n][0] for n in names]), np.array([rows[n][1] for n in names])
        except KeyError as exc:
            raise ParameterError("names", exc.args[0], one_of(sorted(rows))) from exc
