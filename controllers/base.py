"""What a controller must provide to run in ``biped_mj.sim`` (``Controller``).

A run builds its controller with ``factory(model, table, limits)``: ``model`` the analytic
``biped_mj.robot.model.Biped``, ``table`` the reference stride
(``biped_mj.gait.table.StrideTable``), ``limits`` (8,) the actuators' force limits (N m, or N
for Robot II's knee slides) in MuJoCo actuator order. ``examples/custom_controller.py`` is a
complete one in about 40 lines.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

STANCE, FLIGHT = 0, 1  # values of ``Controller.phase``


@runtime_checkable
class Controller(Protocol):
    """The minimum a controller provides. ``control`` is called once per physics step.

    Order: the run calls ``reset`` at its start (``ClosedLoop.start``/``set_state``), then per
    step ``control`` after MuJoCo's ``mj_step1`` (kinematics, collision) and before
    ``mj_step2`` (forces, integration), with copies of the state. Any controller other than
    ``controllers.tracker.RunningTracker`` itself runs in the Python form of the same loop
    (``biped_mj.sim.loop``), under the same rules (falls, instability).

    The run reads ``stride``, ``phase`` and ``support`` after every step: they label the log
    (``rollout.npz``'s ``stride``, ``phase``, ``support`` columns), decide which leg is the
    paper's support leg in the paper-frame log, and end the run after the requested strides
    (a controller that never counts a stride runs until a fall or the time cap). Count
    touchdowns from ``toe_force`` (the tracker: the swing toe at 30 N). ``isinstance(c,
    Controller)`` checks only that these members exist.
    """

    @property
    def stride(self) -> int:
        """Touchdowns since the start (the run ends when it reaches the requested strides)."""
        ...

    @property
    def phase(self) -> int:
        """``STANCE`` (0) or ``FLIGHT`` (1)."""
        ...

    @property
    def support(self) -> int:
        """The support leg (stance) or the leg that left the ground last (flight): 0 left,
        1 right."""
        ...

    def reset(self, support: int = 0, t: float = 0.0) -> None:
        """Start in stance on leg ``support`` at time ``t`` (s)."""
        ...

    def control(self, t: float, qpos: Array, qvel: Array, toe_force: Array) -> Array:
        """Actuator commands (8,) in MuJoCo actuator order (N m; N for knee slides), clipped
        by MuJoCo to ``limits``.

        ``t`` s; ``qpos`` (nq,), ``qvel`` (nv,) MuJoCo's state (root slide x, slide z, hinge y,
        then the joints); ``toe_force`` (2,) N, the normal force of the floor on the left and
        right toe from the contact sensors (one physics step old, as a real sensor's).
        """
        ...


# Optional: ``reference_mj`` (8,) the joint reference in MuJoCo joint order (logged as
# ``ref_joint``; NaN when absent) and ``events`` [(name, t)] (recorded in the summary).
ControllerFactory = Callable[[Any, Any, Array], Controller]
