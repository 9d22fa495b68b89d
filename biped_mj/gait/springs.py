"""A gait's knee spring: what a gait file records of the spring it was designed with, and the
spring model (``params.Params``) that loading it selects.

A gait optimised together with a knee spring (``biped-mj gait optimize --springs``,
``biped_mj.gait.collocation``) records it as the top-level field ``springs`` of the gait file
(kept by ``spec.GaitSpec.extra``)::

    "springs": {"joint": "knee", "stiffness": k, "rest": r,
                "stiffness_unit": "N m/rad" | "N/m", "rest_unit": "rad" | "m"}

(``params.KneeSprings.to_json``: Robot I's torsional knee spring on the flexion, Robot II's
linear spring on the slide; docs/design.md, section 3). A gait without the field was designed
for the robot without springs.
"""

from __future__ import annotations

from biped_mj.gait.spec import GaitSpec
from biped_mj.params import PARAMS, KneeSprings, Params, check_robot, with_springs

SPRINGS_FIELD = "springs"  # the gait file's top-level field


def gait_springs(spec: GaitSpec, robot: str) -> KneeSprings:
    """The knee springs ``spec`` was designed with (none when it records none)."""
    check_robot(robot)
    if SPRINGS_FIELD not in spec.extra:
        return KneeSprings()
    return KneeSprings.from_json(robot, spec.extra[SPRINGS_FIELD])


def gait_params(spec: GaitSpec, robot: str, params: Params = PARAMS) -> Params:
    """``params`` with the knee springs ``spec`` records (``params`` itself when none)."""
    if SPRINGS_FIELD not in spec.extra:
        return params
    return with_springs(gait_springs(spec, robot), params)
