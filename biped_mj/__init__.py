"""biped_mj: two planar 9-link running bipeds (rotary and prismatic knees) in MuJoCo.

Importing the package selects MuJoCo's offscreen EGL backend (``MUJOCO_GL=egl``) unless the
environment already chose one: it must be set before mujoco is first imported.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
