"""The one parameter table: the paper's Table 1 and constants, and the project's own choices.

Every other module (the analytic model, the MJCF generator, the gait, the controllers) reads the
values here; nothing else types a length or a mass in.

Units: metres, kilograms, kg m^2, seconds, radians, newtons.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

G = 9.81  # m/s^2, gravitational acceleration


@dataclass(frozen=True)
class Link:
    """One rigid link of the planar biped (paper Table 1 and Table 2).

    ``l`` is the link length, ``a`` the distance of its centre of mass (COM) from the link's
    lower end (the end nearer the ground in standing), ``m`` its mass and ``inertia`` its moment
    of inertia about the plane normal through the COM.
    """

    name: str
    l: float  # m, length l_i
    a: float  # m, COM distance from the lower end a_i
    m: float  # kg, mass m_i
    inertia: float  # kg m^2, I_i about the plane normal through the COM


@dataclass(frozen=True)
class BodyTable:
    """Paper Table 1 (M = 65 kg, H = 1.8 m, beta = 90 deg; Dempster's segment data)."""

    total_mass: float = 65.0  # kg, M (paper section 2)
    height: float = 1.8  # m, H (paper section 2)
    elbow_angle: float = math.pi / 2  # rad, beta (paper section 2): fixed elbow angle
    torso_with_head: float = 0.8460  # m, l_t (paper section 2): whole trunk + head
    foot: Link = Link("foot", l=0.2232, a=0.1116, m=0.9425, inertia=0.0106)  # links 1 & 6
    shank: Link = Link("shank", l=0.4428, a=0.2502, m=3.0225, inertia=0.0540)  # links 2 & 5
    thigh: Link = Link("thigh", l=0.4410, a=0.2502, m=6.5000, inertia=0.1320)  # links 3 & 4
    # link 7: l_7 is hip to shoulder; a_7 > l_7 because the COM includes the head.
    torso: Link = Link("torso", l=0.5184, a=0.5580, m=37.5700, inertia=2.5483)
    # links 8 & 9: Table 1 gives l - a = 0.2711 (COM below the shoulder); a is derived.
    arm: Link = Link("arm", l=0.3960, a=0.3960 - 0.2711, m=3.2500, inertia=0.1729)

    def link(self, i: int) -> Link:
        """Link ``i`` in the paper's numbering (1..9)."""
        if i not in range(1, 10):
            raise ValueError(f"link number {i!r} is not a paper link; allowed: 1..9")
        return (
            self.foot, self.shank, self.thigh, self.thigh, self.shank, self.foot,
            self.torso, self.arm, self.arm,
        )[i - 1]

    @property
    def links(self) -> tuple[Link, ...]:
        """Links 1..9 in paper order."""
        return tuple(self.link(i) for i in range(1, 10))

    @property
    def leg_length(self) -> float:
        """m, ankle to hip with the knee straight (shank + thigh)."""
        return self.shank.l + self.thigh.l

    @property
    def mass_sum(self) -> float:
        """kg, sum of the nine link masses (equals ``total_mass`` to Table 1's rounding)."""
        return sum(k.m for k in self.links)


@dataclass(frozen=True)
class RunSpec:
    """The paper's running gait timing (section 5)."""

    speed: float = 2.0  # m/s
    stance: float = 0.267  # s, single support
    flight: float = 0.200  # s

    @property
    def stride(self) -> float:
        """s, one stance plus one flight (the paper's "0.427 s" is a slip for 0.467 s)."""
        return self.stance + self.flight

    @property
    def cycle(self) -> float:
        """s, two strides: both legs once."""
        return 2.0 * self.stride

    @property
    def stride_length(self) -> float:
        """m, distance travelled in one stride."""
        return self.speed * self.stride


@dataclass(frozen=True)
class Actuation:
    """Actuator limits of the project's robots (not in the paper).

    Set to the order of human peak joint moments in running for a 65 kg runner (sagittal
    peaks of roughly 3-4 N m/kg at the knee and ankle: Novacheck, "The biomechanics of running",
    Gait & Posture 7, 1998) with margin for a tracking controller.
    """

    hip: float = 400.0  # N m
    knee: float = 400.0  # N m (Robot I)
    knee_force: float = 4000.0  # N (Robot II prismatic knee, about 6 body weights)
    ankle: float = 400.0  # N m
    shoulder: float = 100.0  # N m


@dataclass(frozen=True)
class JointRanges:
    """Joint ranges of the MJCF models, human-like (not in the paper)."""

    hip: tuple[float, float] = (-1.2, 2.2)  # rad, MuJoCo hip hinge (q7 - q_thigh)
    knee: tuple[float, float] = (0.0, 2.6)  # rad, knee flexion (q_thigh - q_shank) >= 0
    knee_slide: tuple[float, float] = (0.0, 0.35)  # m, Robot II knee compression q3, q5
    ankle: tuple[float, float] = (-2.6, 1.2)  # rad, (q_shank - q_foot)
    shoulder: tuple[float, float] = (-2.0, 2.0)  # rad, (q7 - q_arm)


@dataclass(frozen=True)
class ContactSpec:
    """The toe contact of the MJCF models (MuJoCo, not in the paper).

    A stiff contact keeps the loaded toe still, which is what the paper's stance model assumes.
    """

    toe_radius: float = 0.005  # m, toe sphere
    friction: float = 1.0  # tangential friction coefficient
    solref_timeconst: float = 0.004  # s, >= 2 timesteps (MuJoCo refuses less)
    impratio: float = 10.0  # elliptic cone, keeps tangential slip small
    timestep: float = 0.001  # s


@dataclass(frozen=True)
class KneeSprings:
    """Parallel knee springs (not in the paper: its motive for prismatic knees is that they
    "can hold springs to store energy"). The same spring sits on both knees, in parallel with
    the knee motor; stiffness 0 (the default) is no spring.

    The spring acts on the knee's joint coordinate theta in MuJoCo's sign (``model.JOINT_NAMES``;
    Robot I: the knee flexion q_thigh - q_shank, rad, >= 0 bent; Robot II: the knee slide, m,
    positive shortening the leg) with the torque (force) tau_s = -k (theta - theta_rest) and the
    potential energy k (theta - theta_rest)^2 / 2. In the MJCF it is the knee joint's
    ``stiffness`` and ``springref`` (MuJoCo: qfrc_spring = -stiffness (qpos - qpos_spring),
    qpos_spring = springref; the knees' ref is 0). Robot I uses the rotary fields, Robot II the
    slide fields.
    """

    knee_stiffness: float = 0.0  # N m/rad, Robot I's torsional knee spring
    knee_rest: float = 0.0  # rad, Robot I's knee flexion at which that spring is relaxed
    slide_stiffness: float = 0.0  # N/m, Robot II's linear spring on the knee slide
    slide_rest: float = 0.0  # m, Robot II's slide (compression) at which it is relaxed

    def __post_init__(self) -> None:
        for name in ("knee_stiffness", "knee_rest", "slide_stiffness", "slide_rest"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ValueError(f"KneeSprings.{name} = {v!r}; allowed: a finite number")
        for name in ("knee_stiffness", "slide_stiffness"):
            if getattr(self, name) < 0.0:
                raise ValueError(
                    f"KneeSprings.{name} = {getattr(self, name)!r}; allowed: >= 0"
                )

    def for_robot(self, robot: str) -> tuple[float, float]:
        """(stiffness, rest) of ``robot``'s knee spring: N m/rad and rad for Robot I, N/m and
        m for Robot II."""
        if check_robot(robot) == "I":
            return self.knee_stiffness, self.knee_rest
        return self.slide_stiffness, self.slide_rest

    def active(self, robot: str) -> bool:
        """Whether ``robot`` has a knee spring (stiffness > 0)."""
        return self.for_robot(robot)[0] > 0.0

    @staticmethod
    def of(robot: str, stiffness: float, rest: float) -> KneeSprings:
        """The springs with ``robot``'s knee spring set (the other robot's fields zero)."""
        if check_robot(robot) == "I":
            return KneeSprings(knee_stiffness=float(stiffness), knee_rest=float(rest))
        return KneeSprings(slide_stiffness=float(stiffness), slide_rest=float(rest))

    def to_json(self, robot: str) -> dict[str, float | str]:
        """``robot``'s knee spring as a JSON object (what a gait file records)."""
        k, r = self.for_robot(robot)
        unit = ("N m/rad", "rad") if robot == "I" else ("N/m", "m")
        return {"joint": "knee", "stiffness": k, "rest": r,
                "stiffness_unit": unit[0], "rest_unit": unit[1]}

    @staticmethod
    def from_json(robot: str, data: object) -> KneeSprings:
        """Inverse of ``to_json`` (ValueError on a malformed object)."""
        if not isinstance(data, dict) or not {"stiffness", "rest"} <= set(data):
            raise ValueError(f"knee spring {data!r}; allowed: an object with 'stiffness' and "
                             "'rest' (numbers)")
        for key in ("stiffness", "rest"):
            v = data[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"knee spring {key} {v!r}; allowed: a finite number")
        return KneeSprings.of(robot, data["stiffness"], data["rest"])


@dataclass(frozen=True)
class Params:
    """Everything physical about the project's robots, in one frozen object.

    A spring model is ``dataclasses.replace(PARAMS, springs=KneeSprings(...))`` or a named
    preset (``with_springs``)."""

    body: BodyTable = field(default_factory=BodyTable)
    run: RunSpec = field(default_factory=RunSpec)
    actuation: Actuation = field(default_factory=Actuation)
    ranges: JointRanges = field(default_factory=JointRanges)
    contact: ContactSpec = field(default_factory=ContactSpec)
    springs: KneeSprings = field(default_factory=KneeSprings)
    g: float = G  # m/s^2


PARAMS = Params()

ROBOTS = ("I", "II")


def check_robot(robot: str) -> str:
    """Return ``robot`` if it names a robot, else raise ``ValueError`` listing the valid names."""
    if robot not in ROBOTS:
        raise ValueError(f"unknown robot {robot!r}; allowed: {', '.join(ROBOTS)}")
    return robot


# Named spring models. "none": today's robots. "codesigned": each robot's knee spring from the
# co-design of spring and stride at 2 m/s, stance 0.267 s, flight 0.2 s (``biped-mj gait
# springs``, ``biped_mj.gait.codesign``: stiffness and rest optimised with the collocated
# stride for the motors' E_abs), exactly as the built-in gaits springs_i.json and
# springs_ii.json record them (the study's record biped_mj/gait/builtin/springs_study.json;
# a test checks they agree).
SPRING_PRESETS: dict[str, KneeSprings] = {
    "none": KneeSprings(),
    "codesigned": KneeSprings(
        knee_stiffness=978.0597263881624, knee_rest=1.2896523958728563,  # N m/rad, rad
        slide_stiffness=11458.6702665148, slide_rest=0.04020209803554974,  # N/m, m
    ),
}


def with_springs(preset: str | KneeSprings, params: Params | None = None) -> Params:
    """``params`` (default ``PARAMS``) with the knee springs of ``preset`` (a name of
    ``SPRING_PRESETS`` or a ``KneeSprings``)."""
    base = PARAMS if params is None else params
    if isinstance(preset, KneeSprings):
        return replace(base, springs=preset)
    if preset not in SPRING_PRESETS:
        raise ValueError(f"unknown spring model {preset!r}; allowed: "
                         f"{', '.join(SPRING_PRESETS)}")
    return replace(base, springs=SPRING_PRESETS[preset])
