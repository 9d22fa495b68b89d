"""Paper coordinates <-> MuJoCo's qpos/qvel/qacc/qfrc, both ways, with the support-leg labels.

MuJoCo's coordinates (``mjcf`` module) are left/right and relative::

    qpos = [x_hip, z_hip, pitch, hip_l, knee_l, ankle_l, hip_r, knee_r, ankle_r,
            shoulder_l, shoulder_r]

Paper coordinates are support/swing and absolute, ``[x_b, y_b, q1..q9]`` (``model`` module),
with (x_b, y_b) the support toe. ``support`` says which leg is links 1-3: 0 for left, 1 for
right (per sample, or one value for all). With the left leg in support, links 1, 2, 3 are the
left foot, shank, thigh, links 4, 5, 6 the right thigh, shank, foot, arm 8 the left arm and arm 9
the right arm; with the right leg in support the labels swap (1<->6, 2<->5, 3<->4, 8<->9 for
Robot I; Robot II's legs 2<->4 and slides 3<->5), which is the relabelling at each touchdown.

Every map is x_mj = f(x_paper) with f affine in the angles except the root position (the hip),
so rates map through the Jacobian J = df/dq (11x11): qvel = J qd, and generalized forces map
through its transpose: qfrc_paper = J^T qfrc_mj (power is preserved).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from biped_mj.robot.model import N_COORD, Biped

Array = NDArray[np.float64]

# MuJoCo hinge/slide order after the root: hip_l, knee_l, ankle_l, hip_r, knee_r, ankle_r,
# shoulder_l, shoulder_r; each entry is the paper joint (JOINT_NAMES index) it equals.
_JOINT_OF_MJ = {
    0: (2, 1, 0, 3, 4, 5, 6, 7),  # left leg in support
    1: (3, 4, 5, 2, 1, 0, 7, 6),  # right leg in support
}
MJ_JOINT_NAMES = (
    "hip_l", "knee_l", "ankle_l", "hip_r", "knee_r", "ankle_r", "shoulder_l", "shoulder_r"
)


def joint_permutation(support: int) -> NDArray[np.int_]:
    """Index array p with mj_joint_values = paper_joint_values[:, p] (each (N, 8))."""
    if support not in (0, 1):
        raise ValueError(f"support must be 0 (left) or 1 (right), got {support!r}")
    return np.array(_JOINT_OF_MJ[support])


class Bridge:
    """Maps between the paper frame of ``model`` and MuJoCo's coordinates of the MJCF robot."""

    def __init__(self, model: Biped) -> None:
        self.model = model
        # B[s]: qpos[2:] = B[s] @ q[2:]  (pitch = -q7, then the MuJoCo joints)
        self._b = {}
        self._b_inv = {}
        for s in (0, 1):
            b = np.zeros((9, 9))
            b[0, 6] = -1.0
            b[1:] = model.joint_matrix[1:][joint_permutation(s)]
            self._b[s] = b
            self._b_inv[s] = np.linalg.inv(b)

    @staticmethod
    def _support(support: int | Array, n: int) -> NDArray[np.int_]:
        s = np.broadcast_to(np.asarray(support, dtype=int), (n,))
        if not np.isin(s, (0, 1)).all():
            raise ValueError("support must be 0 (left) or 1 (right)")
        return s

    def _per_side(self, mats: dict[int, Array], s: NDArray[np.int_], x: Array) -> Array:
        out = np.empty_like(x)
        for side in (0, 1):
            m = s == side
            if m.any():
                out[m] = x[m] @ mats[side].T
        return out

    def jacobian(self, q: Array, support: int | Array) -> Array:
        """J = d(qpos)/d(q_paper), (N, 11, 11)."""
        q = np.atleast_2d(q)
        s = self._support(support, len(q))
        jac = np.zeros((len(q), N_COORD, N_COORD))
        jac[:, :2] = self.model.point_jacobian("hip", q)
        for side in (0, 1):
            jac[s == side, 2:, 2:] = self._b[side]
        return jac

    # ---------------------------------------------------------------- paper -> MuJoCo
    def to_mujoco(
        self, q: Array, qd: Array | None = None, qdd: Array | None = None,
        support: int | Array = 0,
    ) -> tuple[Array, Array | None, Array | None]:
        """qpos, qvel, qacc (each (N, 11)) from paper q, qd, qdd."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        s = self._support(support, len(q))
        qd = None if qd is None else np.atleast_2d(qd)
        qdd = None if qdd is None else np.atleast_2d(qdd)
        if qdd is not None and qd is None:
            raise ValueError("qdd needs qd: the hip acceleration depends on the rates")
        hip, hip_v, hip_a = self.model.point("hip", q, qd, qdd)
        qpos = np.empty_like(q)
        qpos[:, :2] = hip
        qpos[:, 2:] = self._per_side(self._b, s, q[:, 2:])
        qvel = qacc = None
        if qd is not None:
            qvel = np.empty_like(q)
            qvel[:, :2] = hip_v
            qvel[:, 2:] = self._per_side(self._b, s, qd[:, 2:])
        if qdd is not None:
            qacc = np.empty_like(q)
            qacc[:, :2] = hip_a
            qacc[:, 2:] = self._per_side(self._b, s, qdd[:, 2:])
        return qpos, qvel, qacc

    # ---------------------------------------------------------------- MuJoCo -> paper
    def from_mujoco(
        self, qpos: Array, qvel: Array | None = None, qacc: Array | None = None,
        support: int | Array = 0,
    ) -> tuple[Array, Array | None, Array | None]:
        """Paper q, qd, qdd (each (N, 11)) from qpos, qvel, qacc; the base is the support toe."""
        qpos = np.atleast_2d(np.asarray(qpos, dtype=float))
        s = self._support(support, len(qpos))
        q = np.zeros_like(qpos)
        q[:, 2:] = self._per_side(self._b_inv, s, qpos[:, 2:])
        hip0, _, _ = self.model.point("hip", q)  # hip with the base at the origin
        q[:, :2] = qpos[:, :2] - hip0
        qd = qdd = None
        if qvel is not None:
            qvel = np.atleast_2d(qvel)
            qd = np.zeros_like(q)
            qd[:, 2:] = self._per_side(self._b_inv, s, qvel[:, 2:])
            _, hip_v0, _ = self.model.point("hip", q, qd)
            qd[:, :2] = qvel[:, :2] - hip_v0
        if qacc is not None:
            if qvel is None:
                raise ValueError("qacc needs qvel: the toe acceleration depends on the rates")
            qacc = np.atleast_2d(qacc)
            qdd = np.zeros_like(q)
            qdd[:, 2:] = self._per_side(self._b_inv, s, qacc[:, 2:])
            _, _, hip_a0 = self.model.point("hip", q, qd, qdd)
            qdd[:, :2] = qacc[:, :2] - hip_a0
        return q, qd, qdd

    # ------------------------------------------------------------------------ forces
    def force_to_paper(self, qfrc: Array, q: Array, support: int | Array = 0) -> Array:
        """Generalized force in paper coordinates, J^T qfrc_mj, (N, 11)."""
        jac = self.jacobian(q, support)
        return np.einsum("nij,ni->nj", jac, np.atleast_2d(qfrc))

    def force_to_mujoco(self, frc: Array, q: Array, support: int | Array = 0) -> Array:
        """Generalized force in MuJoCo coordinates, J^-T frc_paper, (N, 11)."""
        jac = self.jacobian(q, support)
        return np.linalg.solve(np.transpose(jac, (0, 2, 1)), np.atleast_2d(frc)[..., None])[..., 0]

    def joints_to_mujoco(self, t_joint: Array, support: int | Array = 0) -> Array:
        """Paper joint torques (N, 8), ``JOINT_NAMES`` order -> MuJoCo joint order."""
        t_joint = np.atleast_2d(t_joint)
        s = self._support(support, len(t_joint))
        out = np.empty_like(t_joint)
        for side in (0, 1):
            m = s == side
            out[m] = t_joint[m][:, joint_permutation(side)]
        return out

    def joints_to_paper(self, mj_joint: Array, support: int | Array = 0) -> Array:
        """MuJoCo joint order (N, 8) -> paper ``JOINT_NAMES`` order."""
        mj_joint = np.atleast_2d(mj_joint)
        s = self._support(support, len(mj_joint))
        out = np.empty_like(mj_joint)
        for side in (0, 1):
            m = s == side
            tmp = np.empty_like(mj_joint[m])
            tmp[:, joint_permutation(side)] = mj_joint[m]
            out[m] = tmp
        return out
