"""A custom controller plugged into the project's closed loop (``controllers.base.Controller``).

``HoldPose`` is plain joint PD holding the joint angles of the run's first state (mid-stance
of the reference). It does not balance a runner, so the robot falls within about a second,
which is fine: the point is the interface. Run: ``.venv/bin/python examples/custom_controller.py
[I|II] [strides]``.
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np

from biped_mj.sim.rollout import Rollout, simulate
from controllers.base import FLIGHT, STANCE

Array = np.ndarray

TOUCHDOWN_N = 30.0  # N on the swing toe: a touchdown (the tracker uses the same)


class HoldPose:
    """Joint PD to the first qpos; counts touchdowns from the toe forces."""

    def __init__(self, model: Any, table: Any, limits: Array) -> None:  # the factory's call
        self.kp, self.kd = 2.0 * limits, 0.1 * limits  # per rad (m) and per rad/s (m/s)
        self.reset()

    def reset(self, support: int = 0, t: float = 0.0) -> None:
        self.stride, self.phase, self.support = 0, STANCE, support
        self.target: Array | None = None  # joint angles to hold, read at the first control call

    def control(self, t: float, qpos: Array, qvel: Array, toe_force: Array) -> Array:
        if self.target is None:
            self.target = qpos[3:].copy()  # qpos: root x, z, pitch, then the 8 joints
        if toe_force[1 - self.support] > TOUCHDOWN_N:  # the other toe lands: a stride
            self.stride, self.support = self.stride + 1, 1 - self.support
        self.phase = STANCE if toe_force.max() > 1.0 else FLIGHT
        return self.kp * (self.target - qpos[3:]) - self.kd * qvel[3:]


def main(robot: str = "I", strides: int = 3) -> Rollout:
    """Run ``HoldPose`` on ``robot`` for up to ``strides`` strides and print the outcome."""
    ro = simulate(robot, "consistent", strides=strides, controller_factory=HoldPose,
                  progress=False)
    s = ro.summary
    outcome = f"fell ({s['fall_reason']})" if s["fell"] else "still running"
    print(f"Robot {robot}, HoldPose: {s['sim_steps']} steps ({ro.arrays['t'][-1]:.3f} s), "
          f"{s['strides_completed']} strides, {outcome}")
    return ro


if __name__ == "__main__":
    main(*(sys.argv[1:2] or ["I"]), *(int(a) for a in sys.argv[2:3]))
