"""MJCF of both robots and their scenes, generated from the parameter table (``biped_mj.params``).

Files, after MuJoCo Menagerie's layout (the committed ``mjcf/*.xml`` are this module's output;
``biped-mj mjcf`` rewrites them and a test checks they are current):

- ``robot_i.xml``, ``robot_ii.xml`` (``robot_xml``): the robot alone: compiler, physics options,
  defaults, its materials, the body tree, actuators, sensors and the ``home`` keyframe. No floor
  and no light: loaded alone it falls forever, as a Menagerie robot file does.
- ``scene_robot_i.xml``, ``scene_robot_ii.xml`` (``scene_xml``): ``<include file="robot_i.xml"/>``
  plus the world: floor plane, light, skybox, fixed side camera, visual settings (offscreen
  buffer, headlight). ``python -m mujoco.viewer --mjcf mjcf/scene_robot_i.xml`` shows the robot
  standing.

The package never reads these files: ``scene_model`` compiles the scene string with the robot
string as an in-memory asset (``MjModel.from_xml_string(scene, assets)``), so an installed
wheel needs no repository tree. Both routes give the same model (a test checks).

Frames (docs/design.md, section 3): world x forward, z up; paper y = world z. The root is the torso
with a planar joint (slide x, slide z, hinge y), its origin at the hip. Every hinge turns about
+y, and each body's +z points from the link's lower end to its upper end, so a link's paper
angle is minus the sum of the hinge angles from the root. Leg and arm bodies have their origin
at their upper joint and extend along -z. Robot II's knee is a slide along the leg: the shank
slides up the thigh by q (m), positive shortening the leg.

qpos0 stands: the torso body sits at the standing hip height h = l_shank + l_thigh + l_foot +
toe radius (1.112 m) and the ``rootz`` slide has ``ref="h"``, so with every joint at zero the
toes rest on the floor (sphere bottoms at z = 0) and ``qpos[1]`` is still the hip height in world
z (MuJoCo places a slide at ``pos + axis (qpos - ref)``; for hip heights within [h/2, 2h] that
difference and sum are exact in floating point, so the kinematics are bit for bit those of a
torso at the origin). The ``home`` keyframe equals qpos0.

Sensors ``grf_l``, ``grf_r``: the net force of the world body's geoms (in a scene: the floor, the
only world geom the toes collide with) on each toe sphere, world frame, N; ``body1="world"``
keeps the robot file compilable alone.

Knee springs (``params.KneeSprings``, stiffness 0 by default): a knee joint with a spring gets
``stiffness`` and ``springref`` (MuJoCo's joint spring, qfrc_spring = -stiffness (qpos -
springref), the knee's ref being 0), on both knees; without one the attributes are left out, so
``mjcf/*.xml`` (the robots without springs) do not change.

Inertia: Table 1 gives I about the plane normal, which is MuJoCo's y axis. The other two axes
only matter out of plane, where the planar joints allow no motion; they are set to I (x) and
I/10 (z, the link axis), which satisfies the triangle inequality MuJoCo checks.
"""

from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import quoteattr

import mujoco

from biped_mj.io import atomic_write_text
from biped_mj.params import PARAMS, ROBOTS, Params, check_robot

# The repository's mjcf/ folder (only meaningful in a source checkout; nothing at run time
# reads it: see ``scene_model``).
REPO_ROOT = Path(__file__).resolve().parents[2]
MJCF_DIR = REPO_ROOT / "mjcf"
SIDES = ("l", "r")
HOME_KEY = "home"  # keyframe name, equal to qpos0: standing straight on both toes


def robot_file(robot: str) -> str:
    """File name of ``robot``'s MJCF (``robot_i.xml`` or ``robot_ii.xml``)."""
    return f"robot_{check_robot(robot).lower()}.xml"


def scene_file(robot: str) -> str:
    """File name of ``robot``'s scene (``scene_robot_i.xml`` or ``scene_robot_ii.xml``)."""
    return f"scene_{robot_file(robot)}"


def mjcf_path(robot: str) -> Path:
    """Path of the committed robot MJCF of ``robot`` in a source checkout."""
    return MJCF_DIR / robot_file(robot)


def scene_path(robot: str) -> Path:
    """Path of the committed scene MJCF of ``robot`` in a source checkout."""
    return MJCF_DIR / scene_file(robot)




def _f(x: float) -> str:
    return f"{x:.10g}"


def standing_height(params: Params = PARAMS) -> float:
    """m: hip height (world z) with every joint at zero and the toe spheres on the floor
    (shank + thigh + foot + toe radius), as the MJCF writes it (``_f``, 10 significant digits):
    the torso's height, ``rootz``'s ref and qpos0[1]."""
    b = params.body
    return float(_f(b.leg_length + b.foot.l + params.contact.toe_radius))


def _inertial(pos_z: float, mass: float, inertia: float) -> str:
    return (
        f'<inertial pos="0 0 {_f(pos_z)}" mass="{_f(mass)}" '
        f'diaginertia="{_f(inertia)} {_f(inertia)} {_f(inertia / 10)}"/>'
    )


def robot_xml(robot: str, params: Params = PARAMS) -> str:
    """The MJCF document of ``robot`` ("I" or "II") alone (no floor), as a string."""
    check_robot(robot)
    b, rng, act, con = params.body, params.ranges, params.actuation, params.contact
    f, s, t, tor, arm = b.foot, b.shank, b.thigh, b.torso, b.arm
    standing = standing_height(params)  # m, hip height with every angle zero
    head_r = 0.11  # m, visual/collision head sphere
    trunk_top = b.torso_with_head - 2 * head_r

    k_spring, rest_spring = params.springs.for_robot(robot)
    # the knee spring (params.KneeSprings): written only when there is one, so the robots
    # without springs are the same files as before springs existed
    spring = (
        f' stiffness="{_f(k_spring)}" springref="{_f(rest_spring)}"' if k_spring > 0.0 else ""
    )

    def leg(side: str) -> str:
        color = "leg_near" if side == "l" else "leg_far"
        if robot == "I":
            knee_joint = (
                f'<joint name="knee_{side}" class="knee" range="{_f(rng.knee[0])} '
                f'{_f(rng.knee[1])}"{spring}/>'
            )
        else:
            knee_joint = (
                f'<joint name="knee_{side}" class="knee_slide" range="{_f(rng.knee_slide[0])} '
                f'{_f(rng.knee_slide[1])}"{spring}/>'
            )
        shank_pos = f"0 0 {_f(-t.l)}"
        return f"""
      <body name="thigh_{side}" pos="0 0 0">
        {_inertial(-(t.l - t.a), t.m, t.inertia)}
        <joint name="hip_{side}" class="hip"/>
        <geom name="thigh_{side}" class="limb" material="{color}" size="0.06"
              fromto="0 0 0 0 0 {_f(-t.l)}"/>
        <body name="shank_{side}" pos="{shank_pos}">
          {_inertial(-(s.l - s.a), s.m, s.inertia)}
          {knee_joint}
          <geom name="shank_{side}" class="limb" material="{color}" size="0.04"
                fromto="0 0 {_f(-0.02 if robot == 'I' else 0.0)} 0 0 {_f(-(s.l - 0.05))}"/>
          <body name="foot_{side}" pos="0 0 {_f(-s.l)}">
            {_inertial(-(f.l - f.a), f.m, f.inertia)}
            <joint name="ankle_{side}" class="ankle"/>
            <geom name="foot_{side}" class="limb" material="{color}" size="0.012"
                  fromto="0 0 0 0 0 {_f(-(f.l - 0.07))}"/>
            <geom name="toe_{side}" class="toe" pos="0 0 {_f(-f.l)}"/>
            <site name="toe_{side}" pos="0 0 {_f(-f.l)}" size="0.01"/>
          </body>
        </body>
      </body>"""

    def arm_body(side: str) -> str:
        color = "leg_near" if side == "l" else "leg_far"
        return f"""
      <body name="arm_{side}" pos="0 0 {_f(tor.l)}">
        {_inertial(-(arm.l - arm.a), arm.m, arm.inertia)}
        <joint name="shoulder_{side}" class="shoulder"/>
        <geom name="arm_{side}" class="limb" material="{color}" size="0.035"
              fromto="0 0 0 0 0 {_f(-arm.l)}"/>
      </body>"""

    knee_gain = "knee" if robot == "I" else "knee_slide"
    knee_limit = act.knee if robot == "I" else act.knee_force
    actuators = "\n".join(
        f'    <motor name="{j}_{side}" joint="{j}_{side}" class="{cls}" '
        f'ctrlrange="{_f(-lim)} {_f(lim)}"/>'
        for side in SIDES
        for j, cls, lim in (
            ("hip", "hip", act.hip), ("knee", knee_gain, knee_limit), ("ankle", "ankle", act.ankle)
        )
    )
    actuators += "\n" + "\n".join(
        f'    <motor name="shoulder_{side}" joint="shoulder_{side}" class="shoulder" '
        f'ctrlrange="{_f(-act.shoulder)} {_f(act.shoulder)}"/>'
        for side in SIDES
    )
    sensors = "\n".join(
        f'    <contact name="grf_{side}" body1="world" geom2="toe_{side}" data="force" '
        f'reduce="netforce"/>'
        for side in SIDES
    )
    all_joints = [f"{j}_{side}" for side in SIDES for j in ("hip", "knee", "ankle")] + [
        f"shoulder_{side}" for side in SIDES
    ]
    sensors += "\n" + "\n".join(
        f'    <actuatorfrc name="frc_{j}" actuator="{j}"/>' for j in all_joints
    )
    sensors += "\n" + "\n".join(
        f'    <actuatorvel name="vel_{j}" actuator="{j}"/>' for j in all_joints
    )
    sensors += """
    <subtreecom name="com_pos" body="torso"/>
    <subtreelinvel name="com_vel" body="torso"/>
    <subtreeangmom name="angmom" body="torso"/>"""
    knee_range = rng.knee if robot == "I" else rng.knee_slide
    name = f"biped_mj robot {robot}"
    description = (
        "rotary knees" if robot == "I" else "prismatic (telescopic) knees"
    )
    return f"""<!-- {name}: planar 9-link running biped with {description}.
     Generated by biped_mj.robot.mjcf from biped_mj/params.py (paper Table 1); do not edit by hand:
     run `biped-mj mjcf` to regenerate. Units: m, kg, s, rad, N. The robot alone, without a
     floor: load {scene_file(robot)} (floor, light) to see it stand. qpos0 = keyframe "home":
     standing straight on both toes. -->
<mujoco model={quoteattr(name)}>
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{_f(con.timestep)}" cone="elliptic" impratio="{_f(con.impratio)}"
          integrator="implicitfast"/>

  <asset>
    <material name="torso" rgba="0.85 0.55 0.25 1"/>
    <material name="leg_near" rgba="0.20 0.45 0.80 1"/>
    <material name="leg_far" rgba="0.55 0.65 0.80 1"/>
    <material name="toe" rgba="0.9 0.1 0.1 1"/>
  </asset>

  <default>
    <default class="biped">
      <joint axis="0 1 0" damping="0" armature="0" limited="true"/>
      <geom contype="2" conaffinity="1" condim="3" friction="{_f(con.friction)} 0 0"
            solref="{_f(con.solref_timeconst)} 1"/>
      <motor gear="1" ctrllimited="true"/>
      <default class="hip"><joint range="{_f(rng.hip[0])} {_f(rng.hip[1])}"/></default>
      <default class="knee"><joint range="{_f(knee_range[0])} {_f(knee_range[1])}"/></default>
      <default class="knee_slide">
        <joint type="slide" axis="0 0 1" range="{_f(rng.knee_slide[0])} {_f(rng.knee_slide[1])}"/>
      </default>
      <default class="ankle"><joint range="{_f(rng.ankle[0])} {_f(rng.ankle[1])}"/></default>
      <default class="shoulder">
        <joint range="{_f(rng.shoulder[0])} {_f(rng.shoulder[1])}"/>
      </default>
      <default class="limb"><geom type="capsule"/></default>
      <default class="toe">
        <geom type="sphere" size="{_f(con.toe_radius)}" material="toe" priority="1"/>
      </default>
      <default class="root">
        <joint limited="false" armature="0" damping="0"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="torso" pos="0 0 {_f(standing)}" childclass="biped">
      <camera name="side" mode="trackcom" pos="0 -4 0" xyaxes="1 0 0 0 0 1"/>
      <joint name="rootx" class="root" type="slide" axis="1 0 0"/>
      <joint name="rootz" class="root" type="slide" axis="0 0 1" ref="{_f(standing)}"/>
      <joint name="rooty" class="root" type="hinge" axis="0 1 0"/>
      {_inertial(tor.a, tor.m, tor.inertia)}
      <geom name="pelvis" class="limb" material="torso" size="0.09" fromto="0 -0.08 0 0 0.08 0"/>
      <geom name="trunk" class="limb" material="torso" size="0.12"
            fromto="0 0 0.05 0 0 {_f(trunk_top)}"/>
      <geom name="head" type="sphere" material="torso" size="{_f(head_r)}"
            pos="0 0 {_f(b.torso_with_head - head_r)}"/>
      <site name="hip" pos="0 0 0" size="0.02"/>
      <site name="shoulder" pos="0 0 {_f(tor.l)}" size="0.02"/>
{leg("l")}
{leg("r")}
{arm_body("l")}
{arm_body("r")}
    </body>
  </worldbody>

  <actuator>
{actuators}
  </actuator>

  <sensor>
{sensors}
  </sensor>

  <keyframe>
    <key name="{HOME_KEY}" qpos="0 {_f(standing)} 0 0 0 0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
"""


def scene_xml(robot: str, params: Params = PARAMS) -> str:
    """The scene of ``robot`` as a string: ``<include file="robot_*.xml"/>``, the floor plane,
    light, skybox, fixed side camera and visual settings (MuJoCo Menagerie's ``scene.xml``)."""
    check_robot(robot)
    con = params.contact
    name = f"biped_mj robot {robot} scene"
    return f"""<!-- {name}: {robot_file(robot)} on a floor, with light and sky.
     Generated by biped_mj.robot.mjcf; do not edit by hand: run `biped-mj mjcf` to regenerate.
     View: python -m mujoco.viewer --mjcf mjcf/{scene_file(robot)} -->
<mujoco model={quoteattr(name)}>
  <include file="{robot_file(robot)}"/>

  <statistic center="0 0 0.9" extent="2"/>
  <visual>
    <global offwidth="1280" offheight="720"/>
    <quality shadowsize="0" offsamples="0"/>
    <headlight ambient="0.5 0.5 0.5" diffuse="0.5 0.5 0.5" specular="0 0 0"/>
  </visual>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.70 0.90" rgb2="0.95 0.97 1"
             width="256" height="256"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.84 0.86" rgb2="0.62 0.64 0.68"
             width="512" height="512" mark="edge" markrgb="0.2 0.2 0.2"/>
    <material name="grid" texture="grid" texrepeat="2 2" texuniform="true"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 -2 4" dir="0 0.4 -1" directional="true" castshadow="false"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="grid" contype="1" conaffinity="2"
          condim="3" friction="{_f(con.friction)} 0 0" solref="{_f(con.solref_timeconst)} 1"/>
    <camera name="side_fixed" pos="1 -4.5 1.0" xyaxes="1 0 0 0 0 1"/>
  </worldbody>
</mujoco>
"""


def scene_assets(robot: str, params: Params = PARAMS) -> dict[str, bytes]:
    """The in-memory files the scene of ``robot`` includes: {``robot_*.xml``: its MJCF}."""
    return {robot_file(robot): robot_xml(robot, params).encode()}


def scene_model(robot: str, params: Params = PARAMS) -> mujoco.MjModel:
    """The scene of ``robot`` (robot, floor, light) compiled from the generator's strings.

    This is the model every simulation of the package uses; it reads no file, so it works the
    same from a source checkout and from an installed wheel.
    """
    return mujoco.MjModel.from_xml_string(scene_xml(robot, params), scene_assets(robot, params))


def robot_model(robot: str, params: Params = PARAMS) -> mujoco.MjModel:
    """The robot alone (no floor, no contact possible) compiled from the generator's string."""
    return mujoco.MjModel.from_xml_string(robot_xml(robot, params))


def write_mjcf(out_dir: Path | None = None, params: Params = PARAMS) -> list[Path]:
    """Write both robots' MJCF and scenes into ``out_dir`` (atomically) and return the paths.

    ``out_dir`` defaults to the source checkout's ``mjcf/``; an installed package has none, so
    there it must be given (ValueError otherwise).
    """
    if out_dir is None:
        if not (REPO_ROOT / "pyproject.toml").is_file():
            raise ValueError(
                f"no source checkout around {Path(__file__).resolve().parent}: the committed "
                "mjcf/ folder exists only there; pass an output directory"
            )
        out_dir = MJCF_DIR
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for robot in ROBOTS:
        paths.append(atomic_write_text(out_dir / robot_file(robot), robot_xml(robot, params)))
        paths.append(atomic_write_text(out_dir / scene_file(robot), scene_xml(robot, params)))
    return paths
