"""Running gaits as periodic cubic splines through breakpoints, and their inverse kinematics.

A gait (paper section 4) prescribes, over one cycle (two strides), the hip, both ankles, both
foot angles and the torso angle; inverse kinematics gives the shank and thigh (Robot I) or the
leg angle and knee slide (Robot II); the arms follow the thighs (Eqs 13, 14).

Gait file format (JSON, ``"format": "biped_mj-gait"``, ``"version": 1``)::

    {
      "format": "biped_mj-gait", "version": 1,
      "name": "paper", "description": "...", "sources": ["..."],
      "robot": null,                       # or "I" / "II" when designed for one robot
      "speed_mps": 2.0, "stance_s": 0.267, "flight_s": 0.2,
      "channels": {
        "hip":     {"t_s": [...], "x_m": [...], "y_m": [...]},
        "ankle_1": {"t_s": [...], "x_m": [...], "y_m": [...]},   # leg A (the left leg)
        "ankle_6": {"t_s": [...], "x_m": [...], "y_m": [...]},   # leg B (the right leg)
        "foot_1":  {"t_s": [...], "q_rad": [...]},               # leg A foot angle
        "foot_6":  {"t_s": [...], "q_rad": [...]},               # leg B foot angle
        "torso":   {"t_s": [...], "q_rad": [...]}                # q7
      }
    }

Other top-level fields (for example an optimiser's ``cost`` and ``bounds``) are kept as they are
(``GaitSpec.extra``) and reported beside the gait's energies.

Conventions:

- Paper frame (``model`` module): x forward, y up, metres; a link angle is measured from the
  vertical, counter-clockwise positive, with u(q) = (-sin q, cos q) from the link's lower end to
  its upper end. A foot's lower end is its toe, so ankle = toe + l1 u(q_foot).
- Times cover one cycle [0, T_cycle), T_cycle = 2 (stance_s + flight_s). Each channel has its
  own strictly increasing breakpoint times (at least 4) in [0, T_cycle), any number of them.
  Each channel is a scipy ``CubicSpline`` with ``bc_type="periodic"`` of period T_cycle (the
  first breakpoint is repeated at t0 + T_cycle); x channels are splined as x - speed t, which is
  periodic, so x advances by speed T_cycle per cycle. Rates and accelerations are the splines'
  analytic derivatives, carried through the inverse kinematics by the chain rule.
- t = 0 is the touchdown of leg A. Stride k = floor(t / T_stride); each stride is stance
  [0, stance_s) then flight. Leg A is the support leg (links 1-3) in even strides, leg B in odd.

Inverse kinematics (``GaitTrajectory.sample``): with D = hip - ankle, d = |D| and theta the
angle of D from the vertical,

- Robot I: law of cosines at the ankle (alpha) and at the hip (beta); shank = theta - alpha,
  thigh = theta + beta, so knee flexion q_thigh - q_shank = alpha + beta >= 0 (the human way:
  knee in front of the hip-ankle line). Requires d <= l2 + l3, and the ankle below the hip (with
  the ankle above the hip the front-bent knee would point backwards).
- Robot II: leg angle = theta, knee slide = l2 + l3 - d in [0, slide_max].
- Arms: Robot I q8 = q4, q9 = q3 (Eq 13); Robot II q8 = q4, q9 = q2 (Eq 14).

In stance the base (x_b, y_b) is the support toe ankle_s - l1 u(q1) and its rates are set to
zero (the paper's stance model: toe fixed); ``GaitTrajectory.support_toe`` gives the spline toe
so that its drift can be reported. In flight links 1-3 stay the leg that just left the ground
and the base is its toe with its true rates.

The built-in ``paper`` gait (``gaits/paper.json``) is written by ``design_paper_gait``: the
paper's breakpoints came from photographs that are not published, so the project designs its own
human-like toe-running breakpoints; see that function for the numbers and their sources.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline, make_interp_spline

from biped_mj.io import atomic_write_text
from biped_mj.model import N_COORD, col
from biped_mj.params import PARAMS, Params, check_robot

Array = NDArray[np.float64]

FORMAT = "biped_mj-gait"
VERSION = 1
GAIT_DIR = Path(__file__).resolve().parent / "gaits"
POINT_CHANNELS = ("hip", "ankle_1", "ankle_6")  # (x_m, y_m) channels
ANGLE_CHANNELS = ("foot_1", "foot_6", "torso")  # q_rad channels
CHANNELS = POINT_CHANNELS + ANGLE_CHANNELS
_REACH_TOL = 1e-9  # m: a leg closer than this to straight is treated as out of reach (singular)
_CHECK_DT = 1e-3  # s: validation grid over the cycle (plus every breakpoint)


# --------------------------------------------------------------------------- the file format
@dataclass
class GaitSpec:
    """One gait file in memory. ``channels[name]`` maps ``"t_s"`` and the value keys
    (``"x_m"``, ``"y_m"`` or ``"q_rad"``) to 1-D float arrays of equal length."""

    name: str
    speed_mps: float  # m/s
    stance_s: float  # s
    flight_s: float  # s
    channels: dict[str, dict[str, Array]]
    description: str = ""
    sources: list[str] = field(default_factory=list)
    robot: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)  # other top-level fields, kept as is

    @property
    def stride_s(self) -> float:
        """s, one stance plus one flight."""
        return self.stance_s + self.flight_s

    @property
    def cycle_s(self) -> float:
        """s, two strides."""
        return 2.0 * self.stride_s

    def to_json(self) -> dict[str, Any]:
        """The JSON object of the file format (lists of floats), extra fields after the rest."""
        return {
            "format": FORMAT,
            "version": VERSION,
            "name": self.name,
            "description": self.description,
            "sources": list(self.sources),
            "robot": self.robot,
            "speed_mps": float(self.speed_mps),
            "stance_s": float(self.stance_s),
            "flight_s": float(self.flight_s),
            "channels": {
                c: {k: [float(x) for x in v] for k, v in self.channels[c].items()}
                for c in CHANNELS
            },
            **{k: v for k, v in self.extra.items() if k not in _KNOWN_FIELDS},
        }


_KNOWN_FIELDS = (
    "format", "version", "name", "description", "sources", "robot", "speed_mps", "stance_s",
    "flight_s", "channels",
)


def _value_keys(channel: str) -> tuple[str, ...]:
    return ("x_m", "y_m") if channel in POINT_CHANNELS else ("q_rad",)


def _number(d: dict[str, Any], key: str, where: str, positive: bool = True) -> float:
    if key not in d:
        raise ValueError(f"{where}: missing field {key!r}")
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ValueError(f"{where}: {key} = {v!r} is not a finite number")
    if positive and v <= 0:
        raise ValueError(f"{where}: {key} = {v!r} must be > 0")
    return float(v)


def spec_from_json(data: Any, where: str = "gait") -> GaitSpec:
    """Parse and check the format of a gait JSON object (no kinematic checks)."""
    if not isinstance(data, dict):
        raise ValueError(f"{where}: expected a JSON object, got {type(data).__name__}")
    if data.get("format") != FORMAT:
        raise ValueError(f"{where}: format {data.get('format')!r} is not {FORMAT!r}")
    if data.get("version") != VERSION:
        raise ValueError(f"{where}: version {data.get('version')!r} is not supported; allowed: 1")
    for key in ("name", "channels"):
        if key not in data:
            raise ValueError(f"{where}: missing field {key!r}")
    speed = _number(data, "speed_mps", where, positive=False)
    stance = _number(data, "stance_s", where)
    flight = _number(data, "flight_s", where)
    robot = data.get("robot")
    if robot is not None and robot not in ("I", "II"):
        raise ValueError(f"{where}: robot {robot!r} is not allowed; allowed: null, 'I', 'II'")
    sources = data.get("sources", [])
    if not isinstance(sources, list) or not all(isinstance(s, str) for s in sources):
        raise ValueError(f"{where}: sources must be a list of strings")
    raw = data["channels"]
    if not isinstance(raw, dict):
        raise ValueError(f"{where}: channels must be an object with {', '.join(CHANNELS)}")
    cycle = 2.0 * (stance + flight)
    channels: dict[str, dict[str, Array]] = {}
    for c in CHANNELS:
        if c not in raw or not isinstance(raw[c], dict):
            raise ValueError(f"{where}: missing channel {c!r}")
        entry: dict[str, Array] = {}
        for key in ("t_s", *_value_keys(c)):
            if key not in raw[c]:
                raise ValueError(f"{where}: channel {c!r} is missing field {key!r}")
            v = raw[c][key]
            if not isinstance(v, list) or not all(
                isinstance(x, int | float) and not isinstance(x, bool) for x in v
            ):
                raise ValueError(f"{where}: {c}.{key} must be a list of numbers")
            arr = np.asarray(v, dtype=float)
            if not np.isfinite(arr).all():
                raise ValueError(f"{where}: {c}.{key} has a non-finite value")
            entry[key] = arr
        t = entry["t_s"]
        n = len(t)
        if n < 4:
            raise ValueError(f"{where}: channel {c!r} has {n} breakpoints; allowed: at least 4")
        for key in _value_keys(c):
            if len(entry[key]) != n:
                raise ValueError(
                    f"{where}: {c}.{key} has {len(entry[key])} values but t_s has {n}"
                )
        steps = np.diff(t)
        if (steps <= 0).any():
            i = int(np.argmax(steps <= 0))
            raise ValueError(
                f"{where}: {c}.t_s is not strictly increasing at index {i + 1} "
                f"({t[i]!r} then {t[i + 1]!r})"
            )
        if t[0] < 0 or t[-1] >= cycle:
            bad = t[0] if t[0] < 0 else t[-1]
            raise ValueError(
                f"{where}: {c}.t_s value {bad!r} is outside [0, {cycle!r}) (one cycle)"
            )
        channels[c] = entry
    return GaitSpec(
        name=str(data["name"]), speed_mps=speed, stance_s=stance, flight_s=flight,
        channels=channels, description=str(data.get("description", "")), sources=sources,
        robot=robot, extra={k: v for k, v in data.items() if k not in _KNOWN_FIELDS},
    )


def save_gait(spec: GaitSpec, path: str | os.PathLike[str]) -> Path:
    """Write ``spec`` as a gait JSON file (atomic)."""
    return atomic_write_text(path, json.dumps(spec.to_json(), indent=1) + "\n")


def gait_path(name_or_path: str, robot: str) -> Path:
    """The file ``load_gait`` reads for ``name_or_path`` (built-in name or a path)."""
    if name_or_path == "paper":
        return GAIT_DIR / "paper.json"
    if name_or_path == "consistent":
        return GAIT_DIR / f"consistent_{robot.lower()}.json"
    return Path(name_or_path)


def load_gait(name_or_path: str, robot: str, params: Params = PARAMS) -> GaitSpec:
    """Load and validate a gait: ``"paper"``, ``"consistent"`` (per robot) or a file path.

    Raises ``ValueError`` (one line) for a missing or corrupt file, a format error, or a gait
    this robot cannot follow (``validate``).
    """
    check_robot(robot)
    path = gait_path(name_or_path, robot)
    if name_or_path == "consistent" and not path.exists():
        raise ValueError(
            f"the consistent gait for Robot {robot} has not been generated ({path} is missing); "
            f"generate it with `biped-mj gait optimize --robot {robot}`"
        )
    if not path.exists():
        raise ValueError(f"gait {name_or_path!r}: no such file; allowed: paper, consistent, "
                         "or the path of a gait JSON file")
    if not path.is_file():
        raise ValueError(f"gait {str(path)!r} is not a file")
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"gait file {str(path)!r} is not valid JSON: {e}") from None
    spec = spec_from_json(data, where=f"gait file {str(path)!r}")
    validate(spec, robot, params, where=f"gait file {str(path)!r}")
    return spec


def validate(spec: GaitSpec, robot: str, params: Params = PARAMS, where: str = "gait") -> None:
    """Check that ``robot`` can follow ``spec``: designed for it, legs reachable, knees human.

    Checked on a 1 ms grid over the cycle plus every breakpoint.
    """
    check_robot(robot)
    if spec.robot is not None and spec.robot != robot:
        raise ValueError(
            f"{where}: designed for Robot {spec.robot}, not Robot {robot}; "
            f"allowed: a gait with robot null or {robot!r}"
        )
    traj = GaitTrajectory(spec, robot, params, check=False)
    t = np.unique(np.concatenate(
        [np.arange(0.0, spec.cycle_s, _CHECK_DT)] + [spec.channels[c]["t_s"] for c in CHANNELS]
    ))
    b = params.body
    reach = b.shank.l + b.thigh.l
    hip, _, _ = traj.channel_xy("hip", t)
    for ankle in ("ankle_1", "ankle_6"):
        ank, _, _ = traj.channel_xy(ankle, t)
        dvec = hip - ank
        dist = np.hypot(dvec[:, 0], dvec[:, 1])
        if robot == "I":
            up = dvec[:, 1] <= 0.0
            if up.any():
                i = int(np.argmax(up))
                raise ValueError(
                    f"{where}: {ankle} is {-dvec[i, 1]:.4f} m above the hip at t = {t[i]:.4f} s, "
                    "so Robot I's knee would bend backwards (flexion < 0); allowed: ankle "
                    "below the hip"
                )
            far = dist > reach - _REACH_TOL
            if far.any():
                i = int(np.argmax(dist))
                raise ValueError(
                    f"{where}: hip-to-{ankle} distance {dist[i]:.4f} m at t = {t[i]:.4f} s "
                    f"is more than Robot I's leg can reach; allowed: < l2 + l3 = {reach:.4f} m"
                )
            near = dist < abs(b.shank.l - b.thigh.l) + _REACH_TOL
            if near.any():
                i = int(np.argmin(dist))
                raise ValueError(
                    f"{where}: hip-to-{ankle} distance {dist[i]:.4f} m at t = {t[i]:.4f} s "
                    f"is shorter than Robot I's leg can fold; allowed: > |l2 - l3|"
                )
        else:
            lo, hi = reach - params.ranges.knee_slide[1], reach
            bad = (dist > hi) | (dist < lo)
            if bad.any():
                i = int(np.argmax(np.where(bad, np.abs(dist - (lo + hi) / 2), -1.0)))
                raise ValueError(
                    f"{where}: hip-to-{ankle} distance {dist[i]:.4f} m at t = {t[i]:.4f} s "
                    f"is outside Robot II's telescopic leg; allowed: "
                    f"[l2 + l3 - slide_max, l2 + l3] = [{lo:.4f}, {hi:.4f}] m"
                )


# ------------------------------------------------------------------------ derivative jets
@dataclass(frozen=True)
class _Jet:
    """A time function's value, first and second derivative (arrays of equal shape)."""

    v: Array
    d: Array
    dd: Array

    def __add__(self, o: _Jet | float) -> _Jet:
        if isinstance(o, _Jet):
            return _Jet(self.v + o.v, self.d + o.d, self.dd + o.dd)
        return _Jet(self.v + o, self.d, self.dd)

    def __sub__(self, o: _Jet | float) -> _Jet:
        return self + (-o)

    def __neg__(self) -> _Jet:
        return _Jet(-self.v, -self.d, -self.dd)

    def __mul__(self, o: _Jet | float) -> _Jet:
        if isinstance(o, _Jet):
            return _Jet(
                self.v * o.v, self.d * o.v + self.v * o.d,
                self.dd * o.v + 2.0 * self.d * o.d + self.v * o.dd,
            )
        return _Jet(self.v * o, self.d * o, self.dd * o)

    __rmul__ = __mul__

    def apply(self, f: Array, f1: Array, f2: Array) -> _Jet:
        """Compose with a scalar function with value f, derivative f1, second derivative f2."""
        return _Jet(f, f1 * self.d, f2 * self.d**2 + f1 * self.dd)

    def sqrt(self) -> _Jet:
        s = np.sqrt(self.v)
        return self.apply(s, 0.5 / s, -0.25 / (s * self.v))

    def recip(self) -> _Jet:
        r = 1.0 / self.v
        return self.apply(r, -(r**2), 2.0 * r**3)

    def arccos(self) -> _Jet:
        w = 1.0 - self.v**2
        return self.apply(np.arccos(self.v), -1.0 / np.sqrt(w), -self.v / w**1.5)

    def sin(self) -> _Jet:
        return self.apply(np.sin(self.v), np.cos(self.v), -np.sin(self.v))

    def cos(self) -> _Jet:
        return self.apply(np.cos(self.v), -np.sin(self.v), -np.cos(self.v))


def _angle_from_vertical(dx: _Jet, dy: _Jet) -> _Jet:
    """q with (dx, dy) = r u(q) = r (-sin q, cos q): q = atan2(-dx, dy), with derivatives."""
    r2 = dx.v**2 + dy.v**2
    num1 = dx.v * dy.d - dy.v * dx.d  # = r^2 q'
    q1 = num1 / r2
    dnum1 = dx.v * dy.dd - dy.v * dx.dd  # derivative of num1 (cross terms cancel)
    dr2 = 2.0 * (dx.v * dx.d + dy.v * dy.d)
    q2 = (dnum1 * r2 - num1 * dr2) / r2**2
    return _Jet(np.arctan2(-dx.v, dy.v), q1, q2)


# ------------------------------------------------------------------------------ trajectory
@dataclass
class GaitSamples:
    """Samples of a gait in paper coordinates, per sample labelled for its stride.

    ``q, qd, qdd`` (N, 11) = [x_b, y_b, q1..q9] (m, rad; m for Robot II's slides q3, q5), with
    links 1-3 the support leg of the sample's stride. In stance (x_b, y_b) is the spline's
    support toe and the base columns of qd, qdd are zero; in flight they are that toe's true
    rates. ``phase`` 0 stance / 1 flight, ``stride`` counts strides from t = 0, ``support`` 0 when
    leg A (left) is links 1-3, 1 for leg B (right).
    """

    t: Array  # (N,) s
    q: Array  # (N, 11)
    qd: Array  # (N, 11)
    qdd: Array  # (N, 11)
    phase: NDArray[np.int_]  # (N,)
    stride: NDArray[np.int_]  # (N,)
    support: NDArray[np.int_]  # (N,)


class GaitTrajectory:
    """The splines of a gait and their inverse kinematics for ``robot``, at any time."""

    def __init__(
        self, spec: GaitSpec, robot: str, params: Params = PARAMS, check: bool = True
    ) -> None:
        self.robot = check_robot(robot)
        self.spec = spec
        self.params = params
        if check:
            validate(spec, robot, params)
        period = spec.cycle_s
        self._splines: dict[tuple[str, str], CubicSpline] = {}
        for c in CHANNELS:
            t = spec.channels[c]["t_s"]
            t_ext = np.append(t, t[0] + period)
            for key in _value_keys(c):
                y = spec.channels[c][key]
                if key == "x_m":
                    y = y - spec.speed_mps * t
                y_ext = np.append(y, y[0])
                self._splines[(c, key)] = CubicSpline(t_ext, y_ext, bc_type="periodic")

    @property
    def stride_s(self) -> float:
        """s, one stance plus one flight."""
        return self.spec.stride_s

    @property
    def cycle_s(self) -> float:
        """s, two strides (the period of every spline)."""
        return self.spec.cycle_s

    def _jet(self, channel: str, key: str, t: Array) -> _Jet:
        s = self._splines[(channel, key)]
        v, d, dd = s(t), s(t, 1), s(t, 2)
        if key == "x_m":
            v = v + self.spec.speed_mps * t
            d = d + self.spec.speed_mps
        return _Jet(v, d, dd)

    def channel(self, channel: str, t: Array) -> tuple[Array, Array, Array]:
        """A channel's values, rates and accelerations at times ``t`` (N,): (N, k) each, with
        k = 2 (x, y in m) for a point channel and 1 (rad) for an angle channel."""
        if channel not in CHANNELS:
            raise ValueError(f"unknown channel {channel!r}; allowed: {', '.join(CHANNELS)}")
        t = np.asarray(t, dtype=float)
        jets = [self._jet(channel, k, t) for k in _value_keys(channel)]
        return tuple(np.stack([getattr(j, a) for j in jets], axis=-1) for a in ("v", "d", "dd"))

    def channel_xy(self, channel: str, t: Array) -> tuple[Array, Array, Array]:
        """Alias of ``channel`` for point channels (each (N, 2))."""
        return self.channel(channel, t)

    def timing(self, t: Array) -> tuple[NDArray[np.int_], NDArray[np.int_], NDArray[np.int_]]:
        """(phase, stride, support) at times ``t``: 0/1 stance/flight, stride index, 0/1 leg."""
        t = np.asarray(t, dtype=float)
        stride = np.floor(t / self.stride_s).astype(int)
        local = t - stride * self.stride_s
        phase = (local >= self.spec.stance_s).astype(int)
        return phase, stride, np.mod(stride, 2)

    def _legs(self, t: Array, support: NDArray[np.int_]) -> dict[str, _Jet]:
        """Jets of the support/swing ankles and feet, chosen per sample by ``support``."""
        a_side = support == 0
        out: dict[str, _Jet] = {}
        for role, (ca, cb) in {
            "ankle_s": ("ankle_1", "ankle_6"), "ankle_w": ("ankle_6", "ankle_1"),
        }.items():
            for key, suffix in (("x_m", "x"), ("y_m", "y")):
                ja, jb = self._jet(ca, key, t), self._jet(cb, key, t)
                out[f"{role}_{suffix}"] = _Jet(
                    *(np.where(a_side, getattr(ja, f), getattr(jb, f)) for f in ("v", "d", "dd"))
                )
        for role, (ca, cb) in {"foot_s": ("foot_1", "foot_6"), "foot_w": ("foot_6", "foot_1")
                               }.items():
            ja, jb = self._jet(ca, "q_rad", t), self._jet(cb, "q_rad", t)
            out[role] = _Jet(
                *(np.where(a_side, getattr(ja, f), getattr(jb, f)) for f in ("v", "d", "dd"))
            )
        return out

    def _leg_ik(self, hx: _Jet, hy: _Jet, ax: _Jet, ay: _Jet) -> tuple[_Jet, _Jet, _Jet]:
        """(theta, lower, upper): leg angle and, Robot I, shank and thigh angles; Robot II,
        the leg angle and the slide (lower = theta, upper = slide)."""
        b = self.params.body
        l2, l3 = b.shank.l, b.thigh.l
        dx, dy = hx - ax, hy - ay
        theta = _angle_from_vertical(dx, dy)
        d2 = dx * dx + dy * dy
        d = d2.sqrt()
        if self.robot == "II":
            return theta, theta, -d + (l2 + l3)
        inv_d = d.recip()
        alpha = ((d2 + (l2**2 - l3**2)) * inv_d * (1.0 / (2.0 * l2))).arccos()
        beta = ((d2 + (l3**2 - l2**2)) * inv_d * (1.0 / (2.0 * l3))).arccos()
        return theta, theta - alpha, theta + beta

    def sample(self, t: Array) -> GaitSamples:
        """Paper coordinates and their rates and accelerations at times ``t`` (any shape -> N)."""
        t = np.atleast_1d(np.asarray(t, dtype=float)).ravel()
        n = len(t)
        phase, stride, support = self.timing(t)
        legs = self._legs(t, support)
        hx, hy = self._jet("hip", "x_m", t), self._jet("hip", "y_m", t)
        torso = self._jet("torso", "q_rad", t)
        _, s_lower, s_upper = self._leg_ik(hx, hy, legs["ankle_s_x"], legs["ankle_s_y"])
        _, w_lower, w_upper = self._leg_ik(hx, hy, legs["ankle_w_x"], legs["ankle_w_y"])
        if self.robot == "I":  # q2 shank_s, q3 thigh_s, q4 thigh_w, q5 shank_w
            qs = {2: s_lower, 3: s_upper, 4: w_upper, 5: w_lower}
            qs[8], qs[9] = qs[4], qs[3]  # Eq 13
        else:  # q2 leg_s, q3 slide_s, q4 leg_w, q5 slide_w
            qs = {2: s_lower, 3: s_upper, 4: w_lower, 5: w_upper}
            qs[8], qs[9] = qs[4], qs[2]  # Eq 14
        qs[1], qs[6], qs[7] = legs["foot_s"], legs["foot_w"], torso
        l1 = self.params.body.foot.l
        q1 = legs["foot_s"]
        # toe = ankle_s - l1 u(q1) = ankle_s + l1 (sin q1, -cos q1)
        toe_x = legs["ankle_s_x"] + l1 * q1.sin()
        toe_y = legs["ankle_s_y"] - l1 * q1.cos()
        q, qd, qdd = (np.zeros((n, N_COORD)) for _ in range(3))
        for i, jet in qs.items():
            q[:, col(i)], qd[:, col(i)], qdd[:, col(i)] = jet.v, jet.d, jet.dd
        flight = phase == 1
        for c, jet in ((0, toe_x), (1, toe_y)):
            q[:, c] = jet.v
            qd[:, c] = np.where(flight, jet.d, 0.0)
            qdd[:, c] = np.where(flight, jet.dd, 0.0)
        return GaitSamples(t=t, q=q, qd=qd, qdd=qdd, phase=phase, stride=stride,
                           support=support)

    def support_toe(self, t: Array) -> tuple[Array, Array, Array]:
        """The support toe ankle_s - l1 u(q1) from the splines: position, velocity,
        acceleration (N, 2) each, m, m/s, m/s^2 (the stance model takes it as fixed)."""
        t = np.atleast_1d(np.asarray(t, dtype=float)).ravel()
        _, _, support = self.timing(t)
        legs = self._legs(t, support)
        l1 = self.params.body.foot.l
        q1 = legs["foot_s"]
        tx = legs["ankle_s_x"] + l1 * q1.sin()
        ty = legs["ankle_s_y"] - l1 * q1.cos()
        return tuple(np.stack([getattr(tx, f), getattr(ty, f)], axis=-1) for f in ("v", "d", "dd"))


def load_trajectory(name_or_path: str, robot: str, params: Params = PARAMS) -> GaitTrajectory:
    """``GaitTrajectory(load_gait(name_or_path, robot), robot)`` (validated once)."""
    return GaitTrajectory(load_gait(name_or_path, robot, params), robot, params, check=False)


# ------------------------------------------------------------------- the built-in paper gait
PAPER_SOURCES = [  # "citation. Used for: what"
    "T. F. Novacheck, 'The biomechanics of running', Gait & Posture 7 (1998) 77-95. "
    "Used for: sagittal joint angles over the running cycle (knee flexion about 20 deg at "
    "initial contact, about 40-45 deg at mid-stance, about 90 deg or more in swing; slight "
    "forward trunk lean), stance/swing timing, centre-of-mass excursion decreasing with speed.",
    "P. R. Cavanagh and M. A. Lafortune, 'Ground reaction forces in distance running', "
    "J. Biomech. 13 (1980) 397-406. Used for: vertical ground reaction force of runners "
    "(peak about 2.8 body weights at 4.5 m/s) and its smooth single-hump shape.",
    "C. F. Munro, D. I. Miller and A. J. Fuglevand, 'Ground reaction forces in running: a "
    "reexamination', J. Biomech. 20 (1987) 147-155. Used for: peak vertical force about 2.5 "
    "body weights at 3 m/s rising to about 2.8 at 5 m/s; braking-then-propulsive horizontal "
    "force.",
    "D. E. Lieberman et al., 'Foot strike patterns and collision forces in habitually barefoot "
    "versus shod runners', Nature 463 (2010) 531-535. Used for: forefoot strike with a "
    "plantarflexed foot, the heel lowering after contact, no impact transient.",
    "D. A. Winter, 'Biomechanics and Motor Control of Human Movement', 4th ed., Wiley (2009). "
    "Used for: segment kinematics conventions and reference data.",
    "R. Blickhan, 'The spring-mass model for running and hopping', J. Biomech. 22 (1989) "
    "1217-1227. Used for: the whole-body centre of mass moves like a mass on a leg spring, "
    "ballistic in flight.",
]


# Design numbers of the paper gait (``design_paper_gait`` gives their sources).
HIP_HEIGHT_AT_TOUCHDOWN = 0.95  # m, hip above the ground at touchdown and at toe-off
HIP_LAG_AT_MIDSTANCE = 0.004  # m, hip behind speed t at mid-stance (braking, then propulsion)
TOE_AHEAD_AT_TOUCHDOWN = 0.31  # m, support toe ahead of the hip at touchdown
# (fraction of stance, foot angle deg): forefoot touchdown, heel lowering a little, push-off
STANCE_FOOT_DEG = ((0.0, 60.0), (0.35, 64.0), (0.7, 56.0))
# (fraction of swing, foot angle deg): toe-off, foot hanging below the ankle, reaching forward
SWING_FOOT_DEG = (
    (0.0, 38.0), (0.1, 25.0), (0.25, 20.0), (0.4, 28.0), (0.55, 45.0), (0.7, 60.0),
    (0.85, 64.0),
)
# (fraction of swing, toe height (m)): the toe rising as the heel kicks up behind the body,
# clearing the ground through mid-swing and descending to land
SWING_TOE_HEIGHT = (
    (0.1, 0.035), (0.2, 0.11), (0.3, 0.15), (0.4, 0.15), (0.5, 0.14), (0.6, 0.13),
    (0.7, 0.12), (0.8, 0.09), (0.9, 0.05),
)
SWING_TOE_RISE = 0.2  # fraction of swing over which the toe's forward speed builds up
SWING_TOE_STOP = 0.08  # fraction of swing over which it stops before touchdown
TORSO_RAD = (-0.10, -0.12, -0.11, -0.095)  # rad, q7 at touchdown, mid-stance, toe-off, apex
BREAKPOINT_DT = 1.0 / 60.0  # s, about one video frame at 60 Hz


def _swing_progress(sig: Array) -> Array:
    """Fraction 0 -> 1 of the swing toe's forward travel at swing fractions ``sig``.

    The toe's speed over the ground is (1 - exp(-(s / rise)^2)) (1 - exp(-((1 - s) / stop)^2)),
    normalised: zero speed and acceleration at toe-off and touchdown, a quick rise to a cruise
    and a short stop (a long stop would leave the foot far ahead of the hip before landing).
    """
    s = np.linspace(0.0, 1.0, 4001)
    speed = (1.0 - np.exp(-((s / SWING_TOE_RISE) ** 2))) * (
        1.0 - np.exp(-(((1.0 - s) / SWING_TOE_STOP) ** 2))
    )
    progress = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(s))])
    return np.interp(sig, s, progress / progress[-1])


def design_paper_gait(params: Params = PARAMS) -> GaitSpec:
    """The project's ``paper`` gait: human-like forefoot (toe) running at the paper's timing.

    The paper's breakpoints came from photographs of a person running on the toes at 2 m/s,
    which are not published. This design follows human data and the physics of the paper's
    timing (2 m/s, stance 0.267 s, flight 0.2 s); breakpoints are spaced about one 60 Hz video
    frame apart (16 per stance, 12 per flight), like points digitised from film:

    - Hip height: spring-mass running (Blickhan 1989). In flight the hip follows the ballistic
      parabola of a 0.2 s flight (rise g Tf^2 / 8 = 4.9 cm); in stance it follows the centre of
      mass under a single-hump (half-sine) vertical force whose impulse balances gravity over the
      stride: peak (pi/2)(T_stride / T_stance) = 2.75 body weights, the human range
      (Cavanagh & Lafortune 1980; Munro et al. 1987). The stance dip is then 10.7 cm and the
      whole excursion 15.6 cm, more than a human's 5-10 cm at 2 m/s (Novacheck 1998): the
      paper's 0.2 s flight is about twice a human's at this speed, and a hip path with a human
      excursion would need a much larger force peak with this timing. Hip height 0.95 m at
      touchdown and toe-off (leg 0.884 m plus a raised ankle).
    - Hip forward motion: speed t with a 4 mm lag at mid-stance (braking then propulsion,
      Munro et al. 1987; sin^4 profile, smooth at touchdown and toe-off).
    - Support toe fixed through the stance, 0.31 m ahead of the hip at touchdown (0.224 m behind
      at toe-off). Foot angle q (toe to ankle, from the vertical) 60 deg at a forefoot
      touchdown, the heel lowering a little under load (64 deg), push-off to 38 deg at toe-off
      (running on the toes: the heel never reaches the ground; Lieberman et al. 2010). The ankle
      breakpoints are toe + l1 u(q), so the spline toe stays nearly still.
    - Swing: the toe leaves and lands with zero velocity and acceleration (``_swing_progress``
      for its travel of two stride lengths; height a quintic spline through keys, peaking at
      0.15 m), the heel
      kicking up behind the body early in swing and the knee folding to about 100 deg
      (Novacheck 1998), the leg reaching forward and the toe retracting before touchdown.
    - Torso: forward lean 5-7 deg (q7 about -0.1 rad), leaning most at mid-stance
      (Novacheck 1998).

    Breakpoints are rounded to 1 um, 1 urad and 1 us (coarser rounding shows up as
    noise in the accelerations); ``gaits/paper.json`` is this
    function's output (``python -m biped_mj.gait`` rewrites it).
    """
    run, g = params.run, params.g
    v, ts, tf = run.speed, run.stance, run.flight
    stride, cycle = ts + tf, 2.0 * (ts + tf)
    length = v * stride  # m per stride
    l1 = params.body.foot.l
    n_st, n_fl = round(ts / BREAKPOINT_DT), round(tf / BREAKPOINT_DT)
    n_sw = n_fl + n_st + n_fl  # the swing of one leg: flight, the other leg's stance, flight
    # ---- hip over one stride: stance from the half-sine force model, flight ballistic
    y0 = HIP_HEIGHT_AT_TOUCHDOWN
    v_td = -g * tf / 2.0  # m/s, vertical velocity at touchdown of a ballistic flight
    a_pk = (2.0 * (-v_td) + g * ts) * math.pi / (2.0 * ts)  # m/s^2, peak vertical force / M
    w = math.pi / ts
    t_st = np.arange(n_st) / n_st * ts
    t_fl = ts + np.arange(n_fl) / n_fl * tf
    y_st = y0 + v_td * t_st - g * t_st**2 / 2 + a_pk / w * (t_st - np.sin(w * t_st) / w)
    y_fl = y0 - v_td * (t_fl - ts) - g * (t_fl - ts) ** 2 / 2
    x_st = -HIP_LAG_AT_MIDSTANCE * np.sin(w * t_st) ** 4  # x - v t
    hip_t1 = np.concatenate([t_st, t_fl])
    hip_t = np.concatenate([hip_t1, hip_t1 + stride])
    hip_x = np.tile(np.concatenate([x_st, np.zeros_like(t_fl)]), 2) + v * hip_t
    hip_y = np.tile(np.concatenate([y_st, y_fl]), 2)
    # ---- torso (period one stride)
    q7_t1 = np.array([0.0, 0.5 * ts, ts, ts + 0.5 * tf])
    q7_t = np.concatenate([q7_t1, q7_t1 + stride])
    q7 = np.tile(np.array(TORSO_RAD), 2)
    # ---- leg A over the cycle: foot angle (periodic spline through the keys) and toe path
    t_sw = cycle - ts  # s, swing duration
    key_t = np.array([f * ts for f, _ in STANCE_FOOT_DEG] + [ts + f * t_sw for f, _ in
                                                            SWING_FOOT_DEG])
    key_q = np.radians([q for _, q in STANCE_FOOT_DEG] + [q for _, q in SWING_FOOT_DEG])
    foot = CubicSpline(np.append(key_t, cycle), np.append(key_q, key_q[0]), bc_type="periodic")
    leg_t = np.concatenate([t_st, ts + np.arange(n_sw) / n_sw * t_sw])
    leg_q = foot(leg_t)
    x0 = TOE_AHEAD_AT_TOUCHDOWN  # m, toe x in stance (hip x = 0 at t = 0)
    sig_k = np.array([0.0] + [k[0] for k in SWING_TOE_HEIGHT] + [1.0])
    toe_y_k = np.array([0.0] + [k[1] for k in SWING_TOE_HEIGHT] + [0.0])
    rest = ([(1, 0.0), (2, 0.0)], [(1, 0.0), (2, 0.0)])  # no velocity or acceleration at ends
    sig = np.clip((leg_t - ts) / t_sw, 0.0, 1.0)
    in_swing = sig > 0
    toe_x = x0 + 2.0 * length * _swing_progress(sig)
    toe_y = np.where(in_swing, make_interp_spline(sig_k, toe_y_k, k=5, bc_type=rest)(sig), 0.0)
    ank_x = toe_x - l1 * np.sin(leg_q)
    ank_y = toe_y + l1 * np.cos(leg_q)
    # ---- leg B: one stride later, one stride length ahead, wrapped into [0, cycle)
    tb = leg_t + stride
    wrap = tb >= cycle
    tb = np.where(wrap, tb - cycle, tb)
    xb = ank_x + length - np.where(wrap, 2.0 * length, 0.0)
    order = np.argsort(tb)

    def r(x: Array, digits: int = 6) -> Array:
        return np.round(x, digits)

    channels = {
        "hip": {"t_s": r(hip_t), "x_m": r(hip_x), "y_m": r(hip_y)},
        "ankle_1": {"t_s": r(leg_t), "x_m": r(ank_x), "y_m": r(ank_y)},
        "ankle_6": {"t_s": r(tb[order]), "x_m": r(xb[order]), "y_m": r(ank_y[order])},
        "foot_1": {"t_s": r(leg_t), "q_rad": r(leg_q)},
        "foot_6": {"t_s": r(tb[order]), "q_rad": r(leg_q[order])},
        "torso": {"t_s": r(q7_t), "q_rad": r(q7)},
    }
    return GaitSpec(
        name="paper",
        description=(
            "The project's human-like forefoot (toe) running gait at the paper's timing "
            "(2 m/s, stance 0.267 s, flight 0.2 s); the paper's own breakpoints came from "
            "unpublished photographs. Written by biped_mj.gait.design_paper_gait, whose "
            "docstring gives every design number and its source."
        ),
        sources=list(PAPER_SOURCES), robot=None, speed_mps=v, stance_s=ts, flight_s=tf,
        channels=channels,
    )


if __name__ == "__main__":  # rewrite the built-in paper gait
    print(f"wrote {save_gait(design_paper_gait(), GAIT_DIR / 'paper.json')}")
