"""A readable description of both robots as MuJoCo compiles them (``biped-mj models``).

The tables are read back from the compiled MJCF (``mjcf.robot_xml``), not from the parameter
table, so what they show is what the simulator uses; the link lengths and COM distances a_i
come from ``params`` (MuJoCo has no notion of a link length).
"""

from __future__ import annotations

import mujoco
import numpy as np

from biped_mj.params import PARAMS, ROBOTS, Params, check_robot
from biped_mj.robot.mjcf import robot_file, robot_model, scene_file
from biped_mj.robot.pinned import PINNED_JOINTS

# MuJoCo body of paper links 1..9 when the left (0) or the right (1) leg supports
LINK_BODIES = {
    0: ("foot_l", "shank_l", "thigh_l", "thigh_r", "shank_r", "foot_r", "torso", "arm_l", "arm_r"),
    1: ("foot_r", "shank_r", "thigh_r", "thigh_l", "shank_l", "foot_l", "torso", "arm_r", "arm_l"),
}
_JOINT_TYPES = {
    int(mujoco.mjtJoint.mjJNT_HINGE): "hinge",
    int(mujoco.mjtJoint.mjJNT_SLIDE): "slide",
    int(mujoco.mjtJoint.mjJNT_BALL): "ball",
    int(mujoco.mjtJoint.mjJNT_FREE): "free",
}


def link_body_ids(model: mujoco.MjModel, support: int) -> np.ndarray:
    """Body ids (9,) of paper links 1..9 in a free MJCF robot, ``support`` 0 left / 1 right."""
    if support not in LINK_BODIES:
        raise ValueError(f"support must be 0 (left) or 1 (right), got {support!r}")
    return np.array(
        [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in LINK_BODIES[support]]
    )


def _name(model: mujoco.MjModel, obj: mujoco.mjtObj, i: int) -> str:
    return mujoco.mj_id2name(model, obj, i) or f"#{i}"


def _table(header: tuple[str, ...], rows: list[tuple[str, ...]]) -> list[str]:
    """Left-aligned columns, two spaces apart, indented by four."""
    width = [max(len(r[k]) for r in (header, *rows)) for k in range(len(header))]

    def line(r: tuple[str, ...]) -> str:
        return "    " + "  ".join(c.ljust(w) for c, w in zip(r, width, strict=True)).rstrip()

    return [line(header), line(tuple("-" * w for w in width)), *map(line, rows)]


def describe_model(robot: str, params: Params = PARAMS) -> str:
    """Links, joints, actuators, sensors and total mass of ``robot``'s compiled MJCF."""
    check_robot(robot)
    m = robot_model(robot, params)
    kind = "rotary knees" if robot == "I" else "prismatic telescopic knees"
    out = [
        f"Robot {robot} ({kind}): mjcf/{robot_file(robot)} (on the floor: "
        f"mjcf/{scene_file(robot)})",
        f"  nq {m.nq}, nv {m.nv}, actuators {m.nu}, sensors {m.nsensor}, "
        f"timestep {m.opt.timestep:g} s, gravity {-m.opt.gravity[2]:g} m/s^2",
        "",
        "  links (paper Table 1; MuJoCo body when the left | right leg supports;",
        "         COM offset = body_ipos z from the body origin at the link's upper joint,",
        "         the torso's at the hip; I_yy about the plane normal)",
    ]
    left = link_body_ids(m, 0)
    rows = []
    for i in range(9):
        link = params.body.link(i + 1)
        b = left[i]
        rows.append((
            str(i + 1), link.name, f"{LINK_BODIES[0][i]} | {LINK_BODIES[1][i]}",
            f"{m.body_mass[b]:.4f}", f"{link.l:.4f}", f"{link.a:.4f}",
            f"{m.body_ipos[b, 2]:+.4f}", f"{m.body_inertia[b, 1]:.4f}",
        ))
    out += _table(
        ("link", "name", "body", "mass kg", "length m", "a_i m", "COM offset m", "I_yy kg m^2"),
        rows,
    )
    out += ["", "  joints (angles rad, slides m)"]
    rows = []
    for j in range(m.njnt):
        jtype = _JOINT_TYPES.get(int(m.jnt_type[j]), str(m.jnt_type[j]))
        rng = (
            f"[{m.jnt_range[j, 0]:+.3f}, {m.jnt_range[j, 1]:+.3f}]" if m.jnt_limited[j]
            else "unlimited"
        )
        axis = " ".join(f"{a:+g}" for a in m.jnt_axis[j])
        body = _name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.jnt_bodyid[j]))
        rows.append((_name(m, mujoco.mjtObj.mjOBJ_JOINT, j), jtype, body, axis, rng))
    out += _table(("name", "type", "body", "axis (local)", "range"), rows)
    out += ["", "  actuators (motors; limits N m, or N for a slide)"]
    rows = []
    for a in range(m.nu):
        joint = _name(m, mujoco.mjtObj.mjOBJ_JOINT, int(m.actuator_trnid[a, 0]))
        lo, hi = m.actuator_ctrlrange[a]
        rows.append((
            _name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a), joint, f"{m.actuator_gear[a, 0]:g}",
            f"[{lo:+g}, {hi:+g}]",
        ))
    out += _table(("name", "joint", "gear", "limit"), rows)
    out += ["", "  sensors"]
    rows = []
    for s in range(m.nsensor):
        stype = mujoco.mjtSensor(int(m.sensor_type[s])).name.removeprefix("mjSENS_").lower()
        rows.append((_name(m, mujoco.mjtObj.mjOBJ_SENSOR, s), stype, str(m.sensor_dim[s])))
    out += _table(("name", "type", "dim"), rows)
    total = float(m.body_mass.sum())
    out += [
        "",
        f"  total mass {total:.4f} kg (Table 1 links sum {params.body.mass_sum:.4f} kg; "
        f"paper M = {params.body.total_mass:g} kg)",
        "  toe-pinned variant (biped_mj.robot.pinned, the paper's stance model): 9 dof, joints "
        + ", ".join(PINNED_JOINTS),
    ]
    return "\n".join(out)


def describe_models(params: Params = PARAMS) -> str:
    """``describe_model`` of every robot, separated by blank lines."""
    return "\n\n".join(describe_model(r, params) for r in ROBOTS)
