"""Shared test helpers: seeded random states, compiled models, finite differences.

Random states cover far more than a gait does (every angle within about +-70 deg of the
vertical, Robot II's slides over their whole travel, rates of several rad/s), so the
cross-checks exercise every term; the physics does not care whether a state is a sensible pose.
"""

from __future__ import annotations

import biped_mj  # noqa: F401  (chooses MUJOCO_GL, where the user has not, before mujoco loads)

# isort: split
from collections.abc import Callable

import mujoco
import numpy as np
import pytest
from numpy.typing import NDArray

from biped_mj.params import PARAMS, ROBOTS
from biped_mj.robot.mjcf import scene_model
from biped_mj.robot.model import N_COORD, Biped, col
from biped_mj.robot.pinned import pinned_model

Array = NDArray[np.float64]


def egl_available() -> bool:
    """Whether an offscreen GL context can be made here (MuJoCo's Renderer on a tiny frame)."""
    from biped_mj.sim.rules import load_model

    m, _ = load_model("I")
    try:
        mujoco.Renderer(m, 16, 16).close()
    except Exception:
        return False
    return True

SLIDE_COLS = {"I": (), "II": (col(3), col(5))}


@pytest.fixture(params=ROBOTS, ids=lambda r: f"robot{r}")
def robot(request: pytest.FixtureRequest) -> str:
    """Each robot in turn, "I" and "II"."""
    return request.param


@pytest.fixture
def biped(robot: str) -> Biped:
    """The analytic model of the robot under test."""
    return Biped(robot)


def random_states(
    robot: str, n: int, seed: int, phase: str = "flight"
) -> tuple[Array, Array, Array]:
    """q, qd, qdd (each (n, 11)) drawn from a seeded Generator; stance zeroes the base rates.

    Base (m): position uniform in [-1, 1] x [-0.5, 1.5], rates N(0, 2 m/s) and N(0, 10 m/s^2).
    Angles (rad): uniform in [-1.2, 1.2], rates N(0, 3 rad/s), accelerations N(0, 30 rad/s^2).
    Robot II slides (m): uniform over the knee travel of ``params.JointRanges``, rates N(0, 1),
    accelerations N(0, 10).
    """
    rng = np.random.default_rng(seed)
    q = np.empty((n, N_COORD))
    q[:, 0] = rng.uniform(-1.0, 1.0, n)
    q[:, 1] = rng.uniform(-0.5, 1.5, n)
    q[:, 2:] = rng.uniform(-1.2, 1.2, (n, 9))
    qd = rng.normal(0.0, 3.0, (n, N_COORD))
    qdd = rng.normal(0.0, 30.0, (n, N_COORD))
    qd[:, :2] = rng.normal(0.0, 2.0, (n, 2))
    qdd[:, :2] = rng.normal(0.0, 10.0, (n, 2))
    lo, hi = PARAMS.ranges.knee_slide
    for c in SLIDE_COLS[robot]:
        q[:, c] = rng.uniform(lo, hi, n)
        qd[:, c] = rng.normal(0.0, 1.0, n)
        qdd[:, c] = rng.normal(0.0, 10.0, n)
    if phase == "stance":
        qd[:, :2] = 0.0
        qdd[:, :2] = 0.0
    return q, qd, qdd


def free_model(robot: str, constraints: bool = False) -> mujoco.MjModel:
    """The compiled MJCF robot in its scene (on the floor); by default with constraints (joint
    limits, contacts) disabled, so ``mj_inverse`` at a random state gives the smooth dynamics
    only."""
    m = scene_model(robot)
    if not constraints:
        m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    return m


def pinned(robot: str, constraints: bool = False) -> mujoco.MjModel:
    """The compiled toe-pinned robot, by default with constraints (joint limits) disabled."""
    m = pinned_model(robot)
    if not constraints:
        m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    return m


def rel_err(a: Array, b: Array) -> float:
    """Largest per-sample error relative to that sample's largest |b| entry.

    Per sample (leading axis) rather than per entry, so an entry that happens to be near zero
    does not turn round-off into a large relative error.
    """
    a, b = np.asarray(a), np.asarray(b)
    n = len(b)
    err = np.abs(a - b).reshape(n, -1).max(axis=1)
    scale = np.abs(b).reshape(n, -1).max(axis=1)
    return float((err / scale).max())


def derivative(f: Callable[[float], Array], h: float) -> Array:
    """d f(t) / dt at t = 0 by the 5-point central stencil; error O(h^4) + O(eps |f| / h)."""
    return (8.0 * (f(h) - f(-h)) - (f(2 * h) - f(-2 * h))) / (12.0 * h)


@pytest.fixture
def no_simulation(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fails the test if a closed-loop run starts: bad input must be reported before any."""
    from biped_mj.sim import rollout

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("a simulation started before the bad input was reported")

    monkeypatch.setattr(rollout, "simulate", refuse)
