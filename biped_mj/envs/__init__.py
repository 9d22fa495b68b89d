"""Gymnasium environments of the two running bipeds (optional: ``pip install 'biped_mj[gym]'``).

Importing this package registers ``biped_mj/RobotI-v0`` and ``biped_mj/RobotII-v0``
(``BipedRunEnv`` with ``robot`` "I" or "II", gait "collocated"); ``import biped_mj`` alone does
not import it, nor Gymnasium. Without importing it first, ``gymnasium.make`` also takes
``"biped_mj.envs:biped_mj/RobotI-v0"``. Spaces, reward and episode ends:
``biped_mj.envs.run_env``.
"""

from __future__ import annotations

try:
    import gymnasium
except ImportError as e:  # pragma: no cover - depends on the installation
    raise ImportError(
        "biped_mj.envs needs Gymnasium: pip install 'biped_mj[gym]' (or 'gymnasium>=1.0')"
    ) from e

from biped_mj.envs.run_env import ENERGY_WEIGHT, BipedRunEnv, TrackerPolicy

__all__ = ["ENERGY_WEIGHT", "ENV_IDS", "BipedRunEnv", "TrackerPolicy"]

ENV_IDS = {"I": "biped_mj/RobotI-v0", "II": "biped_mj/RobotII-v0"}

for _robot, _env_id in ENV_IDS.items():
    if _env_id not in gymnasium.registry:
        gymnasium.register(
            id=_env_id,
            entry_point="biped_mj.envs.run_env:BipedRunEnv",
            kwargs={"robot": _robot, "gait": "collocated"},
            max_episode_steps=None,  # the environment truncates itself (max_steps)
        )
