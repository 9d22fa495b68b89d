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

from dataclasses import replace

from biped_mj.gait.spec import GaitSpec
from biped_mj.params import PARAMS, KneeSprings, Params, check_robot, with_springs

SPRINGS_FIELD = "springs"  # the gait file's top-level field

# Co-design bounds (``biped_mj.gait.collocation.Settings.springs``). Stiffness: from none up to
# the knee's actuator limit (params.Actuation: 400 N m, 4000 N) over a stance deflection of
# 0.4 rad (Robot I; the collocated gait flexes its stance knee by about that much) or 8 cm
# (Robot II), beyond which the spring alone would exceed what the motor may apply. Rest: the
# knee's joint range widened to pre-loaded springs (a rest below the range's lower end keeps
# the spring pushing the leg long over the whole travel).
DEFLECTION = {"I": 0.4, "II": 0.08}  # rad, m
REST_RANGE = {"I": (-1.0, 1.5), "II": (-0.2, 0.3)}  # rad, m


def spring_bounds(robot: str, params: Params = PARAMS) -> tuple[tuple[float, float],
                                                                 tuple[float, float]]:
    """((k_lo, k_hi), (rest_lo, rest_hi)) of ``robot``'s knee spring in the co-design: N m/rad
    and rad (Robot I), N/m and m (Robot II)."""
    act = params.actuation
    limit = act.knee if check_robot(robot) == "I" else act.knee_force
    return (0.0, limit / DEFLECTION[robot]), REST_RANGE[robot]


def with_spring_record(spec: GaitSpec, robot: str, springs: KneeSprings) -> GaitSpec:
    """``spec`` with ``springs`` recorded in its ``springs`` field (what ``gait_params`` reads
    back)."""
    return replace(spec, extra={**spec.extra, SPRINGS_FIELD: springs.to_json(robot)})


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
