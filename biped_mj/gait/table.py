"""A stride of a gait as a lookup table for a tracker: shape, phase variable and full state.

The table is sampled on a uniform grid of stride time tau in [0, T] (stance [0, T_s], flight
after), in paper coordinates with links 1-3 the support leg (q, qd, qdd; a tracker forms its
outputs from them). Besides the state it holds the stance phase variable: the angle psi of
the line from the support toe to the hip, measured like a link angle (from the vertical,
counter-clockwise), which decreases monotonically while the body vaults over the toe. A
tracker indexes its reference by psi in stance (so it never fights the passive rotation) and
by time in flight (ballistic).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from biped_mj.robot.model import Biped

if TYPE_CHECKING:  # annotations only (kept out of the kernels' import closure)
    from biped_mj.gait.trajectory import GaitTrajectory

Array = NDArray[np.float64]
SampleFn = Callable[[Array], tuple[Array, Array, Array]]


def hip_angle(model: Biped, q: Array, qd: Array | None = None) -> tuple[Array, Array | None]:
    """psi = angle of toe -> hip from the vertical (rad, CCW positive) and its rate, (N,)."""
    p, v, _ = model.point("hip", q, qd)
    base = np.atleast_2d(q)[:, :2]
    d = p - base
    psi = np.arctan2(-d[:, 0], d[:, 1])
    if qd is None:
        return psi, None
    dv = v - np.atleast_2d(qd)[:, :2]
    r2 = (d**2).sum(axis=1)
    psid = (-dv[:, 0] * d[:, 1] + d[:, 0] * dv[:, 1]) / r2
    return psi, psid


@dataclass
class StrideTable:
    """One stride sampled every ``dtau`` seconds: arrays (n, ...) with n = T / dtau + 1."""

    dtau: float  # s
    stance: float  # s
    stride: float  # s
    q: Array  # (n, 11) paper coordinates
    qd: Array
    qdd: Array
    psi: Array  # (n,) stance phase variable (rad), meaningful for tau <= stance

    @classmethod
    def from_samples(
        cls, model: Biped, sample: SampleFn, stance: float, stride: float, dtau: float = 5e-4
    ) -> StrideTable:
        """Build from ``sample(t) -> (q, qd, qdd)``, each (N, 11), on t in [0, stride]."""
        n = int(round(stride / dtau)) + 1
        tau = np.linspace(0.0, stride, n)
        # t = T belongs to the next stride (legs relabelled): take its left limit
        q, qd, qdd = sample(np.minimum(tau, stride - 1e-9))
        psi, _ = hip_angle(model, q, qd)
        return cls(stride / (n - 1), stance, stride, q, qd, qdd, psi)

    @classmethod
    def from_trajectory(cls, traj: GaitTrajectory, model: Biped) -> StrideTable:
        """The first stride of the gait trajectory ``traj``."""

        def sample(t: Array) -> tuple[Array, Array, Array]:
            s = traj.sample(t)
            return s.q, s.qd, s.qdd

        spec = traj.spec
        return cls.from_samples(model, sample, spec.stance_s, spec.stance_s + spec.flight_s)

    def tau_of_psi(self, psi: float) -> float:
        """Stance time whose reference hip angle equals ``psi`` (psi decreases in stance)."""
        k = int(round(self.stance / self.dtau)) + 1
        ref = self.psi[:k]
        return float(np.interp(-psi, -ref, np.linspace(0.0, (k - 1) * self.dtau, k)))

    def dpsi_dtau(self, tau: float) -> float:
        """Slope of the reference hip angle in stance (rad/s)."""
        k = int(round(self.stance / self.dtau))
        i = min(max(int(tau / self.dtau), 0), k - 1)
        return float((self.psi[i + 1] - self.psi[i]) / self.dtau)
