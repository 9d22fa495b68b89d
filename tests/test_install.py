"""The package works as an installed wheel, with no source tree behind it.

A wheel is built from a copy of the project's sources (offline: ``pip wheel --no-deps
--no-build-isolation --no-index``, with the setuptools of the running environment, which must
build wheels itself: setuptools >= 70.1, as pyproject.toml's build-system and the Makefile
require), installed with ``pip install --target`` into a temporary folder, and run from a
working directory outside the repository by this interpreter (so the dependencies resolve) with
only that folder on PYTHONPATH. The interpreter's editable install of the checkout stays
registered, so the child checks that nothing it imported came from the checkout.

About 10 s on 2 cores (two short pip runs, two interpreter start-ups importing mujoco).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SOURCES = ("pyproject.toml", "README.md", "biped_mj", "controllers")  # what a build reads
PIP_TIMEOUT = 120  # s, per pip run (measured ~1-3 s)
RUN_TIMEOUT = 120  # s, per child interpreter (measured ~3 s)

pytestmark = pytest.mark.install

CHILD = r"""
import json, sys
from pathlib import Path

import numpy as np
import mujoco

from biped_mj.app.cli import main

root, target = Path(sys.argv[1]), Path(sys.argv[2])


def inside(path, folder):
    try:
        Path(path).resolve().relative_to(folder.resolve())
        return True
    except ValueError:
        return False

assert main(["models"]) == 0

from biped_mj.gait.spec import gait_path
from biped_mj.gait.trajectory import load_trajectory
from biped_mj.sim.rules import load_model

m, d = load_model("I")
hip_z0 = float(d.qpos[1])  # reset to home: standing on the floor
for _ in range(200):  # 0.2 s of zero control on the floor
    mujoco.mj_step(m, d)
gaits = {}  # the built-in gaits, read from the installed package data
for name, robot in (("paper", "I"), ("consistent", "I"), ("consistent", "II")):
    assert inside(gait_path(name, robot), target)
    gaits[f"{name} {robot}"] = type(load_trajectory(name, robot)).__name__
from biped_mj.analysis.robustness import BUILTIN_DIR, baseline_sweeps

assert inside(BUILTIN_DIR, target) and len(baseline_sweeps()) > 1  # package data
assert main(["mjcf"]) == 2  # no mjcf/ folder to regenerate outside a checkout: one-line error
assert not (target / "mjcf").exists()

from_checkout = sorted(
    name for name, mod in list(sys.modules.items())
    if getattr(mod, "__file__", None) and inside(mod.__file__, root)
    and not inside(mod.__file__, Path(sys.prefix))  # the checkout's .venv: the dependencies
)
import biped_mj
print(json.dumps({
    "package": biped_mj.__file__, "from_checkout": from_checkout,
    "hip_z0": hip_z0, "hip_z": float(d.qpos[1]), "finite": bool(np.isfinite(d.qpos).all()),
    "warnings": int(sum(w.number for w in d.warning)), "gaits": gaits,
    "in_target": inside(biped_mj.__file__, target),
}))
"""


def _run(cmd: list[str], cwd: Path, timeout: float, env: dict[str, str] | None = None) -> str:
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout, check=False)
    what = " ".join(c if len(c) < 200 else "<script>" for c in cmd)
    assert proc.returncode == 0, f"{what}: exit {proc.returncode}\n{proc.stderr[-3000:]}"
    return proc.stdout


def _builds_wheels_offline() -> bool:
    """Whether this environment's setuptools can build a wheel with no download: bdist_wheel
    is built in from setuptools 70.1 (before, it came from the separate ``wheel`` package)."""
    try:
        major, minor = (int(x) for x in version("setuptools").split(".")[:2])
    except (PackageNotFoundError, ValueError):
        return False
    if (major, minor) >= (70, 1):
        return True
    try:
        version("wheel")
    except PackageNotFoundError:
        return False
    return True


def test_wheel_installs_and_runs_without_the_source_tree(tmp_path: Path) -> None:
    assert _builds_wheels_offline(), (
        "this environment's setuptools cannot build a wheel offline: `make test` installs "
        "setuptools>=70.1 into .venv (or: .venv/bin/pip install 'setuptools>=70.1')"
    )
    src, wheels, target, elsewhere = (tmp_path / n for n in ("src", "wheels", "site", "cwd"))
    for name in SOURCES:  # a copy: an in-tree build would leave build/ in the checkout
        path = ROOT / name
        if path.is_dir():
            shutil.copytree(path, src / name, ignore=shutil.ignore_patterns(
                "__pycache__", "*.egg-info", "*.nbi", "*.nbc"))
        else:
            src.mkdir(exist_ok=True)
            shutil.copy2(path, src / name)
    elsewhere.mkdir()
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "--no-input"]
    _run([*pip, "wheel", "--no-deps", "--no-build-isolation", "--no-index", "-w", str(wheels),
          str(src)], tmp_path, PIP_TIMEOUT)
    (wheel,) = wheels.glob("biped_mj-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    for gait in ("paper", "consistent_i", "consistent_ii", "collocated_i", "collocated_ii",
                 "family_i_1.50", "family_ii_4.50"):  # package data
        assert f"biped_mj/gait/builtin/{gait}.json" in names
    assert "controllers/tracker.py" in names
    assert "biped_mj/scenarios/baseline.json" in names  # the baseline sweep suite
    assert not any(n.startswith("mjcf/") for n in names)  # the models come from strings
    _run([*pip, "install", "--no-deps", "--no-index", "--target", str(target), str(wheel)],
         tmp_path, PIP_TIMEOUT)

    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONSTARTUP")}
    env["PYTHONPATH"] = str(target)
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "numba")  # keep the child off any shared cache
    out = _run([sys.executable, "-c", CHILD, str(ROOT), str(target)], elsewhere, RUN_TIMEOUT,
               env)
    report = json.loads(out.strip().splitlines()[-1])
    assert report["in_target"], report["package"]
    assert report["from_checkout"] == []
    # standing at home, 0.2 s of zero control: Robot I balances on its straight legs (exactly
    # upright, no perturbation), so the hip stays within 1 mm of the standing height 1.112 m
    assert report["finite"] and report["warnings"] == 0
    assert report["hip_z0"] == 1.112
    assert abs(report["hip_z"] - 1.112) <= 1e-3
    assert report["gaits"] == dict.fromkeys(("paper I", "consistent I", "consistent II"),
                                            "GaitTrajectory")
