"""Stride-to-stride stability: Floquet multipliers of the closed loop's return map.

Poincare section: mid-stance, where the stance phase variable psi (toe -> hip angle,
``reference.hip_angle``) crosses its reference value at half the stance time. There the
tracker's state is the robot's (in stance it is indexed by psi; the touchdown blend is over,
the flight corrections are zero), so a restart from a section state resets nothing that
matters. Section coordinates, paper frame and labels of the stride (so one stride, with the
legs swapped, is one return):

    z = [q2..q9, qd1..qd9]   (17; q1 follows from psi = psi*, the base is the fixed toe)

The return map P: z_k -> z_{k+1} is linearised about the fixed point found by running the
nominal closed loop; the eigenvalues of its Jacobian are the Floquet multipliers. Each crossing
is located between two physics steps by linear interpolation in psi.

The Jacobian is fitted, not differenced once. The loop's events (touchdown, lift-off, the
toe's load) fall on 1 ms physics steps, so P is piecewise smooth with jumps of the size of one
step's motion (~1e-3 in rad and rad/s): a central difference of one stride then measures a
jump as often as a slope, whatever its step. Instead each of the 2 x 17 starts z* +- eps e_i
is followed over ``STRIDES_PER_START`` strides and the linear map A with dz_{k+1} = A dz_k
(dz: the deviation from the unperturbed restart from z*, stride by stride) is fitted to all
these transitions (204): the jumps average out, and a decay over several strides is what
stability means.

The fit is ordinary least squares (``fit_linear_map``). The jumps are real: a touchdown one
step earlier changes the state that the next stride starts from, so they are process noise,
dz_{k+1} = A dz_k + w_k with w_k independent of dz_k, under which least squares is consistent
(total least squares, used before, assumes the opposite, noise in the measurement of dz_k,
and its eigenvalues depend on the units of the coordinates: 0.7 or 1.9 for Robot I with the
rates in other units). Least squares is equivariant: z -> S z gives S A S^-1, so the
multipliers do not depend on units. A 95 % interval of the largest modulus comes from a
bootstrap over the 34 perturbed paths (``BOOTSTRAP_SAMPLES`` resamples, fixed seed).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from tqdm import tqdm

from biped_mj.gait.spec import TRACKED_GAIT
from biped_mj.gait.table import hip_angle
from biped_mj.params import check_robot
from biped_mj.robot.model import col
from biped_mj.sim.rollout import ClosedLoop

Array = NDArray[np.float64]

N_SECTION = 17
STRIDES_PER_START = 6  # strides followed from each perturbed start
BOOTSTRAP_SAMPLES = 400  # resamples of the perturbed paths for the interval


class ReturnMap:
    """The mid-stance return map of the closed loop of ``robot`` on ``gait``."""

    def __init__(self, robot: str, gait: str = TRACKED_GAIT) -> None:
        self.loop = ClosedLoop(check_robot(robot), gait)
        tab = self.loop.table
        k = int(round(0.5 * tab.stance / tab.dtau))
        self.psi_star = float(tab.psi[k])
        self.model = self.loop.model

    def _paper(self) -> tuple[Array, Array]:
        lp = self.loop
        q, qd, _ = lp.bridge.from_mujoco(lp.d.qpos, lp.d.qvel, None, lp.ctl.support)
        return q[0], qd[0]

    def run_to_section(self, stride: int, max_steps: int = 2000) -> tuple[Array, Array, Array]:
        """Step until stance of ``stride`` crosses psi*; returns z, and the paper q, qd there."""
        lp = self.loop
        prev: tuple[float, Array, Array] | None = None
        for _ in range(max_steps):
            if not lp.step():
                raise RuntimeError(f"fell before the section ({lp.reason})")
            if lp.ctl.stride == stride and lp.ctl.phase == 0:
                q, qd = self._paper()
                psi = float(hip_angle(self.model, q)[0][0])
                if prev is not None and prev[0] > self.psi_star >= psi:
                    f = (prev[0] - self.psi_star) / (prev[0] - psi)
                    qs = prev[1] + f * (q - prev[1])
                    qds = prev[2] + f * (qd - prev[2])
                    return self.section(qs, qds), qs, qds
                prev = (psi, q, qd)
            elif lp.ctl.stride > stride:
                break
        raise RuntimeError("the section was not reached")

    @staticmethod
    def section(q: Array, qd: Array) -> Array:
        """z (17,) from paper q, qd (11,)."""
        return np.r_[q[col(2) :], qd[col(1) :]]

    def state_from_section(self, z: Array, base: Array, base_rate: Array) -> tuple[Array, Array]:
        """Paper q, qd with q1 solved so that psi = psi* (Newton on one variable)."""
        q = np.zeros(11)
        q[:2] = base
        q[col(2) :] = z[:8]
        q1 = 0.0
        for _ in range(20):
            q[col(1)] = q1
            f = float(hip_angle(self.model, q)[0][0]) - self.psi_star
            q[col(1)] = q1 + 1e-7
            df = (float(hip_angle(self.model, q)[0][0]) - self.psi_star - f) / 1e-7
            q1 -= f / df
            if abs(f) < 1e-13:
                break
        q[col(1)] = q1
        qd = np.r_[base_rate, z[8:]]
        return q, qd

    def follow(
        self, z: Array, base: Array, base_rate: Array, support: int, stride: int, n: int
    ) -> list[Array]:
        """P(z), P(P(z)), ...: start at section state z, run ``n`` strides."""
        out = [self.apply(z, base, base_rate, support, stride)]
        for k in range(1, n):
            out.append(self.run_to_section(stride + 1 + k)[0])
        return out

    def apply(self, z: Array, base: Array, base_rate: Array, support: int, stride: int) -> Array:
        """P(z): start at section state z (stance on ``support``), run one stride."""
        lp = self.loop
        q, qd = self.state_from_section(z, base, base_rate)
        qpos, qvel, _ = lp.bridge.to_mujoco(q, qd, None, support)
        lp.set_state(qpos[0], qvel[0], support=support)
        lp.ctl.stride = stride
        z1, _, _ = self.run_to_section(stride + 1)
        return z1


def fit_linear_map(before: Array, after: Array) -> Array:
    """A (d, d) with after ~ before @ A^T by ordinary least squares; ``before``, ``after``:
    (n, d) deviations, n >= d. Equivariant: before S, after S give S^-1 A S for any invertible
    S (``tests/test_stability.py``), so the eigenvalues do not depend on units."""
    return np.linalg.lstsq(before, after, rcond=None)[0].T


def _leading(before: Array, after: Array) -> float:
    return float(np.abs(np.linalg.eigvals(fit_linear_map(before, after))).max())


def bootstrap_interval(paths: list[Array], level: float = 0.95,
                       samples: int | None = None, seed: int = 0) -> tuple[float, float]:
    """The ``level`` percentile interval of the largest multiplier modulus over resamples of
    whole paths (each (strides + 1, d): the deviations of one perturbed start)."""
    samples = samples or BOOTSTRAP_SAMPLES
    rng = np.random.default_rng(seed)
    values = []
    for _ in range(samples):
        pick = [paths[i] for i in rng.integers(0, len(paths), len(paths))]
        b, a = transitions(pick)
        try:
            values.append(_leading(b, a))
        except np.linalg.LinAlgError:  # a resample without enough distinct paths
            continue
    lo, hi = np.percentile(values, [50 * (1 - level), 50 * (1 + level)])
    return float(lo), float(hi)


def transitions(paths: list[Array]) -> tuple[Array, Array]:
    """(before, after): dz_k and dz_k+1 of every transition of ``paths``."""
    before = [dev[k] for dev in paths for k in range(len(dev) - 1)]
    after = [dev[k + 1] for dev in paths for k in range(len(dev) - 1)]
    return np.array(before), np.array(after)


def floquet(
    robot: str, gait: str = TRACKED_GAIT, settle: int = 12, eps: float = 5e-3,
    progress: bool = True,
) -> dict[str, Any]:
    """Floquet multipliers of the closed loop of ``robot`` (17 of them) and the fixed point;
    ``eps`` (rad, m, rad/s, m/s) the size of each start's perturbation (module docstring)."""
    rm = ReturnMap(robot, gait)
    lp = rm.loop
    lp.start(seed=None)
    history = []
    for k in range(1, settle + 1):
        z, q, qd = rm.run_to_section(k)
        history.append(z)
    support = lp.ctl.support
    base = q[:2].copy()
    base_rate = qd[:2].copy()
    z_star = history[-1]
    # the unperturbed restart from z*, against which each perturbed path is measured (a restart
    # is not exactly the running loop: the solver's warm start and the tracker's memory are new)
    ref = [z_star] + rm.follow(z_star, base, base_rate, support, settle, STRIDES_PER_START)
    paths = []
    bar = tqdm(range(N_SECTION), desc=f"floquet robot {robot}", disable=not progress,
               leave=False)
    for i in bar:
        for sign in (1.0, -1.0):
            dz = np.zeros(N_SECTION)
            dz[i] = sign * eps
            path = [z_star + dz] + rm.follow(z_star + dz, base, base_rate, support, settle,
                                             STRIDES_PER_START)
            paths.append(np.array([z - z0 for z, z0 in zip(path, ref, strict=True)]))
    before, after = transitions(paths)
    jac = fit_linear_map(before, after)
    ci = bootstrap_interval(paths)
    mult = np.linalg.eigvals(jac)
    order = np.argsort(-np.abs(mult))
    mult = mult[order]
    conv = [float(np.abs(history[i + 1] - history[i]).max()) for i in range(len(history) - 1)]
    return {
        "robot": robot,
        "gait": gait,
        "section": "mid-stance: psi (toe -> hip angle) = psi* at half the reference stance",
        "psi_star_rad": rm.psi_star,
        "coordinates": "z = [q2..q9, qd1..qd9] (paper frame)",
        "epsilon": eps,
        "strides_per_start": STRIDES_PER_START,
        "multipliers_real": mult.real,
        "multipliers_imag": mult.imag,
        "multipliers_abs": np.abs(mult),
        "max_abs_multiplier": float(np.abs(mult).max()),
        "max_abs_multiplier_ci95": list(ci),
        "estimator": "ordinary least squares over all transitions; 95 % bootstrap interval "
                     "over the perturbed paths",
        "stable": bool(np.abs(mult).max() < 1.0),
        "section_change_per_stride": conv,
        "fixed_point": z_star,
    }
