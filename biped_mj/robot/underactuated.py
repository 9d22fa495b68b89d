"""Accelerations and torques of the underactuated biped for commanded output accelerations.

With 8 actuated outputs commanded (the joints, or joints with an absolute angle in place of
one), the remaining coordinates follow from the
rows of the equations of motion that no actuator drives: in stance the toe rotation
theta_toe = -q1 (a point contact transmits no moment), in flight the base (x_b, y_b) and
theta_toe (no external force or moment). Write q[2:] = C [theta_toe, theta]; with E the passive
directions in q-space, E^T (M (E z_p + qdd_act) + h) = 0 gives z_p, and the joint torques are the
actuated rows. This is the exact computed torque of a point-footed biped, used both to integrate
gaits (``stride``: ``passive_accelerations``) and, through its single-sample twin in
``fastpath``, by the tracker (``controllers.tracker``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from biped_mj.robot.model import N_COORD, Biped

Array = NDArray[np.float64]


def passive_directions(model: Biped, flight: bool) -> Array:
    """E (p, 11): stance p = 1 (theta_toe), flight p = 3 (x_b, y_b, theta_toe)."""
    r_toe = np.linalg.inv(model.joint_matrix)[:, 0]
    e = np.zeros((3 if flight else 1, N_COORD))
    if flight:
        e[0, 0] = e[1, 1] = 1.0
    e[-1, 2:] = r_toe
    return e


def passive_accelerations(model: Biped, q: Array, qd: Array, qdd_act: Array, flight: bool) -> Array:
    """Accelerations z_p (N, p) of the passive coordinates given the actuated part ``qdd_act``
    (N, 11) of qdd (its passive components zero). Stance: qd's base columns must be zero."""
    e = passive_directions(model, flight)
    bias = model.generalized_forces(q, qd, qdd_act, "flight")
    rhs = -bias @ e.T
    zero = np.zeros_like(q)
    cols = [
        model.generalized_forces(q, zero, np.broadcast_to(ek, q.shape), "flight", gravity=False)
        @ e.T
        for ek in e
    ]
    return np.linalg.solve(np.stack(cols, axis=-1), rhs[..., None])[..., 0]


def output_computed_torque(
    model: Biped, q: Array, qd: Array, outputs: Array, ydd: Array, flight: bool
) -> tuple[Array, Array]:
    """Joint torques (8,) that give the outputs y = outputs @ q[2:] (8 linear combinations
    of q1..q9) the accelerations ``ydd`` (8,), for one sample; also the resulting qdd (11,).
    With knee springs (``params.KneeSprings``) the torques are the motors': the total minus
    ``Biped.spring_joint_torques`` (the springs act on the joints only, so the passive rows
    and qdd do not change).

    The unknown qdd (11) solves, stacked: outputs qdd[2:] = ydd (8 rows); the passive rows
    E^T (M qdd + h) = 0 (stance: the toe, flight: base and toe); in stance qdd[:2] = 0. With
    outputs = the joint matrix, ydd are the joint accelerations themselves; other choices (an
    absolute torso or leg angle as an output) let a tracker hold what the joints alone cannot.
    """
    q = np.asarray(q, dtype=float)[None]
    qd = np.asarray(qd, dtype=float)[None]
    mm = model.mass_matrix(q, "flight")[0]
    h = model.generalized_forces(q, qd, np.zeros_like(q), "flight")[0]
    e = passive_directions(model, flight)
    rows = [np.hstack([np.zeros((8, 2)), outputs]), e @ mm]
    rhs = [ydd, -e @ h]
    if not flight:
        base = np.zeros((2, N_COORD))
        base[0, 0] = base[1, 1] = 1.0
        rows.append(base)
        rhs.append(np.zeros(2))
    qdd = np.linalg.solve(np.vstack(rows), np.concatenate(rhs))
    gen = mm @ qdd + h
    tau, _ = model.joint_torques(gen[None, 2:])
    if model.has_springs:
        tau = tau - model.spring_joint_torques(q)
    return tau[0], qdd
