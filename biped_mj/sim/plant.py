"""The simulated plant: a robot's scene compiled with a scenario's plant, terrain and actuation.

Built with MuJoCo's own model-editing API (``mujoco.MjSpec``) from the generator's scene
(``biped_mj.robot.mjcf.scene_xml``), so the committed MJCF stays the nominal robot and a
scenario never edits XML text:

- fall sensors: one contact sensor per collidable robot geom other than the toes
  (``fall_<geom>``, ``data="found"`` against the world body), so a fall is a contact with any
  world geom: the floor, a step, a height field (``biped_mj.sim.loop`` reads them);
- ``plant``: link masses and inertias scaled together (the controller keeps its nominal model);
- ``actuation``: torque limits scaled, and a first-order lag (``dyntype="filterexact"``,
  time constant ``lag_s``) between the command and the torque;
- ``terrain``: the floor tilted about the world y axis through the origin (``slope_deg``,
  positive uphill), steps as boxes whose tops are ``height_m`` above (or below) the nominal
  floor from ``at_m`` on, the floor's friction, and a seeded height field of ``roughness_m``
  standard deviation (flat within ``FLAT_START_M`` of the start).

The nominal scenario gives the nominal model with the fall sensors added (sensors do not act
on the dynamics: ``tests/test_scenario.py`` checks the logs are bit-identical).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from biped_mj.params import PARAMS, Params, check_robot
from biped_mj.robot.mjcf import scene_assets, scene_xml
from biped_mj.sim.scenario import Scenario, Terrain

TERRAIN_LENGTH_M = 200.0  # m of terrain ahead of the start (a 100-stride run covers ~95 m)
TERRAIN_BACK_M = 5.0  # m of terrain behind the start
BOX_HALF_WIDTH_M = 1.0  # m, half-width of a step box across the (planar) robot's path
HFIELD_CELL_M = 0.05  # m, height-field resolution along the path
FLAT_START_M = 0.6  # m: the height field is flat this far ahead of the start (the first stance)
FALL_SENSOR_PREFIX = "fall_"
TOES = ("toe_l", "toe_r")


def _world_geoms(m: mujoco.MjModel) -> list[int]:
    return [g for g in range(m.ngeom) if m.geom_bodyid[g] == 0]


def fall_geoms(m: mujoco.MjModel) -> list[str]:
    """Names of the robot's geoms other than the toes that can collide with a world geom."""
    world = _world_geoms(m)
    names = []
    for g in range(m.ngeom):
        if m.geom_bodyid[g] == 0:
            continue
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g)
        if name in TOES:
            continue
        if any((m.geom_contype[g] & m.geom_conaffinity[w]) or (m.geom_contype[w] &
                                                                m.geom_conaffinity[g])
               for w in world):
            if not name:
                raise ValueError(f"robot geom {g} has no name; the fall rule names every geom")
            names.append(name)
    return names


def build_plant(
    robot: str, scenario: Scenario | None = None, params: Params = PARAMS
) -> mujoco.MjModel:
    """The compiled plant of ``robot`` under ``scenario`` (None: the nominal one), the scene of
    ``params`` (``mjcf.scene_model``; its knee springs, if any, are the knee joints'
    ``stiffness``/``springref``)."""
    check_robot(robot)
    scenario = scenario or Scenario()
    assets = scene_assets(robot, params)
    spec = mujoco.MjSpec.from_string(scene_xml(robot, params), assets)
    nominal = spec.compile()
    _add_fall_sensors(spec, fall_geoms(nominal))
    _scale_masses(spec, scenario, nominal)
    _actuation(spec, scenario)
    _terrain(spec, scenario.terrain, scenario.seed)
    return spec.compile()


def _add_fall_sensors(spec: mujoco.MjSpec, geoms: list[str]) -> None:
    found = 1 << int(mujoco.mjtConDataField.mjCONDATA_FOUND)
    for g in geoms:
        spec.add_sensor(
            name=FALL_SENSOR_PREFIX + g, type=mujoco.mjtSensor.mjSENS_CONTACT,
            objtype=mujoco.mjtObj.mjOBJ_GEOM, objname=g,
            reftype=mujoco.mjtObj.mjOBJ_BODY, refname="world",
            intprm=[found, 0, 1],  # data "found", reduce none, num 1
        )


def _scale_masses(spec: mujoco.MjSpec, scenario: Scenario, nominal: mujoco.MjModel) -> None:
    plant = scenario.plant
    names = {b.name for b in spec.bodies}
    unknown = sorted(set(plant.body_mass_scale) - names)
    if unknown:
        raise ValueError(f"scenario: plant.body_mass_scale names body {unknown[0]!r}; allowed: "
                         + ", ".join(sorted(n for n in names if n != "world")))
    for b in spec.bodies:
        if b.name == "world":
            continue
        k = plant.mass_scale * plant.body_mass_scale.get(b.name, 1.0)
        if k != 1.0:
            b.mass = b.mass * k
            b.inertia = np.asarray(b.inertia) * k


def _actuation(spec: mujoco.MjSpec, scenario: Scenario) -> None:
    act = scenario.actuation
    for a in spec.actuators:
        if act.limit_scale != 1.0:
            a.ctrlrange = np.asarray(a.ctrlrange) * act.limit_scale
            a.forcerange = np.asarray(a.forcerange) * act.limit_scale
        if act.lag_s > 0.0:
            a.dyntype = mujoco.mjtDyn.mjDYN_FILTEREXACT
            prm = np.zeros(len(a.dynprm))
            prm[0] = act.lag_s
            a.dynprm = prm


def _terrain(spec: mujoco.MjSpec, terrain: Terrain, seed: int) -> None:
    floor = spec.geom("floor")
    if terrain.friction is not None:
        f = np.asarray(floor.friction, dtype=float).copy()
        f[0] = terrain.friction
        floor.friction = f
    if terrain.flat:
        return
    tilt = math.radians(terrain.slope_deg)
    # rotation about world y by -tilt: positive slope rises with x
    quat = np.array([math.cos(-tilt / 2), 0.0, math.sin(-tilt / 2), 0.0])
    levels = [0.0] + [s.height_m for s in terrain.steps]
    bottom = min(levels) - 0.1  # m, boxes reach down below the lowest level
    plane_z = min(levels) if min(levels) < 0.0 else 0.0
    world = spec.worldbody

    def place(x: float, z: float) -> list[float]:  # a point of the untilted terrain, tilted
        c, s = math.cos(tilt), math.sin(tilt)
        return [x * c - z * s, 0.0, x * s + z * c]

    if terrain.roughness_m > 0.0:
        _height_field(spec, terrain, seed, floor, quat, place)
        floor.pos = place(0.0, bottom - 1.0)  # the plane far below: the field is the floor
    else:
        floor.pos = place(0.0, plane_z)
        floor.quat = quat
    edges = [-TERRAIN_BACK_M] + [s.at_m for s in terrain.steps] + [TERRAIN_LENGTH_M]
    for i, top in enumerate(levels):
        if top == plane_z and terrain.roughness_m == 0.0:
            continue  # the plane is this level
        x0, x1 = edges[i], edges[i + 1]
        if top == 0.0 and terrain.roughness_m > 0.0:
            continue  # the height field is the nominal level
        half = [(x1 - x0) / 2, BOX_HALF_WIDTH_M, (top - bottom) / 2]
        world.add_geom(
            name=f"step_{i}", type=mujoco.mjtGeom.mjGEOM_BOX, size=half,
            pos=place((x0 + x1) / 2, (top + bottom) / 2), quat=quat,
            contype=floor.contype, conaffinity=floor.conaffinity, condim=floor.condim,
            friction=floor.friction, solref=floor.solref, solimp=floor.solimp,
            material=floor.material, rgba=[0.7, 0.6, 0.5, 1.0],
        )


def _height_field(spec: mujoco.MjSpec, terrain: Terrain, seed: int, floor, quat, place) -> None:
    """A seeded rough floor over the first level (to the first step), flat at the start."""
    x0 = -TERRAIN_BACK_M
    x1 = terrain.steps[0].at_m if terrain.steps else TERRAIN_LENGTH_M
    ncol = int(round((x1 - x0) / HFIELD_CELL_M)) + 1
    xs = np.linspace(x0, x1, ncol)
    rng = np.random.default_rng([seed, 0x7E77A1])  # terrain stream, independent of the start's
    h = rng.normal(0.0, terrain.roughness_m, ncol)
    h[np.abs(xs) <= FLAT_START_M] = 0.0
    lo, hi = float(h.min()), float(h.max())
    span = max(hi - lo, 1e-6)
    nrow = 3  # across the path: the same profile on each row
    data = np.tile((h - lo) / span, (nrow, 1))
    spec.add_hfield(name="rough", size=[(x1 - x0) / 2, BOX_HALF_WIDTH_M, span, 0.1],
                    nrow=nrow, ncol=ncol, userdata=data.ravel().tolist())
    spec.worldbody.add_geom(
        name="rough_floor", type=mujoco.mjtGeom.mjGEOM_HFIELD, hfieldname="rough",
        pos=place((x0 + x1) / 2, lo), quat=quat, contype=floor.contype,
        conaffinity=floor.conaffinity, condim=floor.condim, friction=floor.friction,
        solref=floor.solref, solimp=floor.solimp, material=floor.material,
    )
