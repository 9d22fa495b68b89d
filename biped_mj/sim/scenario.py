"""A scenario: everything about a run that is not the robot, the gait or the controller.

``Scenario`` is frozen, and its JSON form (``Scenario.from_json``, ``Scenario.to_json``) is what
``biped-mj run --scenario FILE.json`` reads and what a run's ``summary.json`` records, so a run
reproduces from its summary alone. Every key is optional; units are in the key names::

    {"seed": 0,
     "pushes": [{"body": "torso", "stride": 10, "at": "apex", "offset_s": 0.0,
                 "impulse_Ns": [20.0, 0.0], "duration_s": 0.01}],
     "sensing": {"angle_noise_rad": 5e-4, "rate_noise": 0.05, "position_noise_m": 0.0,
                 "delay_steps": 1, "encoder_counts_per_rev": 0, "force_noise_N": 0.0},
     "plant": {"mass_scale": 1.0, "body_mass_scale": {"torso": 1.1}},
     "terrain": {"steps": [{"at_m": 5.0, "height_m": 0.02}], "slope_deg": 0.0,
                 "friction": null, "roughness_m": 0.0},
     "actuation": {"limit_scale": 1.0, "lag_s": 0.0}}

- ``pushes``: a force ``impulse_Ns / duration_s`` (world x, z) on ``body`` for ``duration_s``,
  starting ``offset_s`` after gait event ``at`` of stride ``stride``: ``touchdown`` (stride 0's
  is the start), ``liftoff``, ``apex`` (the centre of mass's vertical velocity turning
  negative in the flight) or ``midstance`` (touchdown plus half the previous stride's measured
  stance; the reference stance for stride 0).
- ``sensing``: what the controller sees. Gaussian noise per coordinate and step, on every
  angle (root pitch, hinges; rad), every position (root x and z, Robot II's knee slides; m),
  every rate (rad/s or m/s) and both toe forces (N); hinge angles quantised to
  ``encoder_counts_per_rev`` (0: exact) after the noise; everything ``delay_steps`` physics
  steps old. Zero noise and delay give the controller exactly the true state.
- ``plant``: the MuJoCo plant's link masses and inertias scaled together (the controller keeps
  its nominal model): all by ``mass_scale``, then each named body by ``body_mass_scale``.
- ``terrain``: floor steps (a box whose top is ``height_m`` above or below the floor from
  ``at_m`` on, world x), a tilted floor (``slope_deg``, positive uphill), the floor's sliding
  friction coefficient (``null``: the model's own) and a seeded height field of
  ``roughness_m`` standard deviation.
- ``actuation``: the plant's torque limits scaled by ``limit_scale``, and a first-order lag of
  time constant ``lag_s`` between command and torque.
- ``seed``: the start's joint-rate perturbation (``sim.rules.START_RATE_NOISE``), the sensor
  noise and the height field all derive from it.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from dataclasses import dataclass, field
from typing import Any

PUSH_EVENTS = ("touchdown", "liftoff", "apex", "midstance")
SEED_MAX = 2**32 - 1


def _finite(name: str, value: float, lo: float = -math.inf, hi: float = math.inf,
            lo_open: bool = False) -> None:
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    ok = ok and (value > lo if lo_open else value >= lo) and value <= hi
    if not ok:
        lo_s = f"> {lo:g}" if lo_open else f">= {lo:g}"
        rng = lo_s if hi == math.inf else f"{lo_s} and <= {hi:g}"
        raise ValueError(f"scenario: {name} = {value!r}; allowed: a finite number {rng}")


def _count(name: str, value: int, lo: int = 0, hi: int = 10**9) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ValueError(f"scenario: {name} = {value!r}; allowed: an integer in [{lo}, {hi}]")


@dataclass(frozen=True)
class PushSpec:
    """A force on one body for a while, timed from a gait event."""

    stride: int = 10
    at: str = "apex"  # one of PUSH_EVENTS
    offset_s: float = 0.0  # s after the event
    impulse_Ns: tuple[float, float] = (0.0, 0.0)  # N s, world x and z
    duration_s: float = 0.01  # s
    body: str = "torso"  # MJCF body name

    def __post_init__(self) -> None:
        _count("pushes.stride", self.stride)
        if self.at not in PUSH_EVENTS:
            raise ValueError(f"scenario: pushes.at = {self.at!r}; allowed: "
                             + ", ".join(PUSH_EVENTS))
        _finite("pushes.offset_s", self.offset_s, 0.0, 10.0)
        if len(self.impulse_Ns) != 2:
            raise ValueError(f"scenario: pushes.impulse_Ns = {list(self.impulse_Ns)!r}; "
                             "allowed: [x, z] in N s")
        for v in self.impulse_Ns:
            _finite("pushes.impulse_Ns", v, -1e4, 1e4)
        _finite("pushes.duration_s", self.duration_s, 0.0, 1.0, lo_open=True)
        if not isinstance(self.body, str) or not self.body:
            raise ValueError(f"scenario: pushes.body = {self.body!r}; allowed: a body name")

    @property
    def force_N(self) -> tuple[float, float]:
        """N, world x and z, while the push lasts."""
        return (self.impulse_Ns[0] / self.duration_s, self.impulse_Ns[1] / self.duration_s)


@dataclass(frozen=True)
class Sensing:
    """Noise, quantisation and delay on what the controller sees."""

    angle_noise_rad: float = 0.0  # rad, std per angle coordinate and step
    position_noise_m: float = 0.0  # m, std per position coordinate (root x, z; slides)
    rate_noise: float = 0.0  # rad/s or m/s, std per rate coordinate and step
    force_noise_N: float = 0.0  # N, std per toe force and step
    encoder_counts_per_rev: int = 0  # hinge angles quantised to 2 pi / counts (0: exact)
    delay_steps: int = 0  # physics steps between the plant's state and what is seen

    def __post_init__(self) -> None:
        for name in ("angle_noise_rad", "position_noise_m", "rate_noise", "force_noise_N"):
            _finite(f"sensing.{name}", getattr(self, name), 0.0, 1e3)
        _count("sensing.encoder_counts_per_rev", self.encoder_counts_per_rev, 0, 2**31)
        _count("sensing.delay_steps", self.delay_steps, 0, 1000)

    @property
    def noisy(self) -> bool:
        """Whether any noise is added (else the seen state is the true one, delayed)."""
        return any((self.angle_noise_rad, self.position_noise_m, self.rate_noise,
                    self.force_noise_N))


@dataclass(frozen=True)
class Plant:
    """The MuJoCo plant's masses against the controller's nominal model."""

    mass_scale: float = 1.0
    body_mass_scale: dict[str, float] = field(default_factory=dict)  # body name -> factor

    def __post_init__(self) -> None:
        _finite("plant.mass_scale", self.mass_scale, 0.0, 100.0, lo_open=True)
        if not isinstance(self.body_mass_scale, dict):
            raise ValueError("scenario: plant.body_mass_scale must be an object of body: factor")
        for k, v in self.body_mass_scale.items():
            _finite(f"plant.body_mass_scale.{k}", v, 0.0, 100.0, lo_open=True)

    def __hash__(self) -> int:
        return hash((self.mass_scale, tuple(sorted(self.body_mass_scale.items()))))


@dataclass(frozen=True)
class Step:
    """From ``at_m`` (world x) on, the floor is ``height_m`` higher (negative: lower)."""

    at_m: float
    height_m: float

    def __post_init__(self) -> None:
        _finite("terrain.steps.at_m", self.at_m, 0.05, 1e4)
        _finite("terrain.steps.height_m", self.height_m, -0.5, 0.5)


@dataclass(frozen=True)
class Terrain:
    """The floor's geometry and friction."""

    steps: tuple[Step, ...] = ()
    slope_deg: float = 0.0  # deg, positive uphill (the floor tilted about the world y axis)
    friction: float | None = None  # sliding friction coefficient of the floor; None: the model's
    roughness_m: float = 0.0  # m, std of a seeded height field (0: flat)

    def __post_init__(self) -> None:
        _finite("terrain.slope_deg", self.slope_deg, -20.0, 20.0)
        if self.friction is not None:
            _finite("terrain.friction", self.friction, 0.0, 10.0, lo_open=True)
        _finite("terrain.roughness_m", self.roughness_m, 0.0, 0.05)
        xs = [s.at_m for s in self.steps]
        if xs != sorted(xs) or len(set(xs)) != len(xs):
            raise ValueError(f"scenario: terrain.steps at_m = {xs}; allowed: strictly increasing")

    @property
    def flat(self) -> bool:
        """The model's own floor: no step, slope or roughness."""
        return not self.steps and self.slope_deg == 0.0 and self.roughness_m == 0.0


@dataclass(frozen=True)
class Actuation:
    """The plant's actuators against the controller's idea of them."""

    limit_scale: float = 1.0  # the torque (force) limits scaled by this
    lag_s: float = 0.0  # s, first-order lag from command to torque (0: none)

    def __post_init__(self) -> None:
        _finite("actuation.limit_scale", self.limit_scale, 0.0, 10.0, lo_open=True)
        _finite("actuation.lag_s", self.lag_s, 0.0, 1.0)


@dataclass(frozen=True)
class Scenario:
    """A run's perturbations and conditions (module docstring)."""

    seed: int = 0
    pushes: tuple[PushSpec, ...] = ()
    sensing: Sensing = Sensing()
    plant: Plant = Plant()
    terrain: Terrain = Terrain()
    actuation: Actuation = Actuation()

    def __post_init__(self) -> None:
        _count("seed", self.seed, 0, SEED_MAX)

    @property
    def nominal_plant(self) -> bool:
        """Whether the plant is the committed MJCF unchanged."""
        return (self.plant == Plant() and self.terrain == Terrain()
                and self.actuation == Actuation())

    # ----------------------------------------------------------------------- JSON
    def to_json(self) -> dict[str, Any]:
        """The JSON object (every field, defaults included)."""
        return _to_json(self)

    @classmethod
    def from_json(cls, data: Any) -> Scenario:
        """Parse a JSON object; a one-line ``ValueError`` naming any unknown key or bad value."""
        return _from_json(cls, data, "scenario")

    def replace(self, path: str, value: Any) -> Scenario:
        """A copy with the value at dotted ``path`` replaced (``"pushes.0.impulse_Ns.0"``,
        ``"sensing.delay_steps"``, ``"seed"``); the sweeps' axes are such paths."""
        data = self.to_json()
        node: Any = data
        keys = path.split(".")
        for i, k in enumerate(keys):
            last = i == len(keys) - 1
            if isinstance(node, list):
                if not k.isdigit() or int(k) >= len(node):
                    raise ValueError(f"sweep axis {path!r}: {k!r} is not an index of a list of "
                                     f"{len(node)}")
                if last:
                    node[int(k)] = value
                else:
                    node = node[int(k)]
            elif isinstance(node, dict):
                if k not in node:
                    raise ValueError(f"sweep axis {path!r}: no key {k!r}; allowed: "
                                     + ", ".join(sorted(node)))
                if last:
                    node[k] = value
                else:
                    node = node[k]
            else:
                raise ValueError(f"sweep axis {path!r}: {'.'.join(keys[:i])} is a value")
        return Scenario.from_json(data)


def _to_json(x: Any) -> Any:
    if dataclasses.is_dataclass(x):
        return {f.name: _to_json(getattr(x, f.name)) for f in dataclasses.fields(x)}
    if isinstance(x, tuple | list):
        return [_to_json(v) for v in x]
    if isinstance(x, dict):
        return {k: _to_json(v) for k, v in x.items()}
    return x


def _from_json(tp: Any, data: Any, where: str) -> Any:
    """``data`` as type ``tp`` (a dataclass, a tuple of one, a float, ...), strictly."""
    hints = typing.get_type_hints(tp) if dataclasses.is_dataclass(tp) else {}
    if dataclasses.is_dataclass(tp):
        if not isinstance(data, dict):
            raise ValueError(f"{where}: expected an object, got {data!r}")
        names = [f.name for f in dataclasses.fields(tp)]
        unknown = sorted(set(data) - set(names))
        if unknown:
            raise ValueError(f"{where}: unknown key {unknown[0]!r}; allowed: {', '.join(names)}")
        kwargs = {k: _convert(hints[k], v, f"{where}.{k}") for k, v in data.items()}
        try:
            return tp(**kwargs)
        except TypeError as e:  # a required field missing
            raise ValueError(f"{where}: {e}") from None
    return _convert(tp, data, where)


def _convert(tp: Any, v: Any, where: str) -> Any:
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if dataclasses.is_dataclass(tp):
        return _from_json(tp, v, where)
    if origin is tuple:
        if not isinstance(v, list):
            raise ValueError(f"{where}: expected a list, got {v!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], x, f"{where}.{i}") for i, x in enumerate(v))
        if len(v) != len(args):
            raise ValueError(f"{where}: expected {len(args)} values, got {v!r}")
        return tuple(_convert(a, x, f"{where}.{i}") for i, (a, x) in enumerate(zip(args, v,
                                                                                   strict=True)))
    if origin is dict:
        if not isinstance(v, dict):
            raise ValueError(f"{where}: expected an object, got {v!r}")
        return {str(k): _convert(args[1], x, f"{where}.{k}") for k, x in v.items()}
    if origin in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        if v is None and type(None) in args:
            return None
        return _convert(next(a for a in args if a is not type(None)), v, where)
    if tp is float:
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise ValueError(f"{where}: expected a number, got {v!r}")
        return float(v)
    if tp is int:
        if isinstance(v, bool) or not (isinstance(v, int) or (isinstance(v, float)
                                                                and v.is_integer())):
            raise ValueError(f"{where}: expected an integer, got {v!r}")
        return int(v)
    if tp is str:
        if not isinstance(v, str):
            raise ValueError(f"{where}: expected a string, got {v!r}")
        return v
    raise TypeError(f"{where}: unsupported field type {tp!r}")
