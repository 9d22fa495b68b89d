"""The house rules of the source tree: the folders show the data flow, and imports follow it.

Levels, bottom to top: the base (parameter table, atomic writes, kernel cache), the robots, the
gaits, the controllers, the simulation, the analysis, the environments, the application (CLI
glue). A module imports only its own level or below, and no import cycle exists at any depth
(imports inside functions count: they are how cycles hide).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

import biped_mj

ROOT = Path(__file__).resolve().parent.parent
LEVELS = (  # (module prefix, level); the longest matching prefix decides
    ("biped_mj", 0), ("biped_mj.params", 0), ("biped_mj.io", 0), ("biped_mj.jit", 0),
    ("biped_mj.robot", 1), ("biped_mj.gait", 2), ("controllers", 3), ("biped_mj.sim", 4),
    ("biped_mj.analysis", 5), ("biped_mj.envs", 6), ("biped_mj.app", 7),
)


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in ("biped_mj", "controllers"):
        for path in sorted((ROOT / pkg).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


MODULES = _modules()


def _level(name: str) -> int:
    best = max((p for p, _ in LEVELS if name == p or name.startswith(p + ".")), key=len)
    return dict(LEVELS)[best]


def _imports(path: Path) -> set[str]:
    """Project modules ``path`` imports, anywhere in the file."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            for a in node.names:
                sub = f"{node.module}.{a.name}"
                found.add(sub if sub in MODULES else node.module)
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
    return {n for n in found if n in MODULES}


GRAPH = {name: _imports(path) - {name} for name, path in MODULES.items()}


def test_every_module_has_a_level() -> None:
    for name in MODULES:
        assert _level(name) >= 0, name


def test_no_import_points_up() -> None:
    up = [f"{a} (level {_level(a)}) imports {b} (level {_level(b)})"
          for a, deps in GRAPH.items() for b in deps if _level(b) > _level(a)]
    assert not up, "\n".join(up)


def test_no_import_cycle() -> None:
    """Depth-first search for a back edge over all project imports."""
    state: dict[str, int] = {}  # 1 on the stack, 2 done
    stack: list[str] = []

    def visit(n: str) -> None:
        state[n] = 1
        stack.append(n)
        for m in sorted(GRAPH[n]):
            if state.get(m) == 1:
                cycle = stack[stack.index(m):] + [m]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if m not in state:
                visit(m)
        stack.pop()
        state[n] = 2

    for n in sorted(GRAPH):
        if n not in state:
            visit(n)


def test_command_line_glue_lives_in_app() -> None:
    """Argument parsing and the per-command functions belong to ``biped_mj.app`` only."""
    offenders = []
    for name, path in MODULES.items():
        if name.startswith("biped_mj.app"):
            continue
        src = path.read_text()
        if re.search(r"^\s*(import argparse|from argparse)", src, re.M) or re.search(
            r"^def \w+_cli\(", src, re.M
        ):
            offenders.append(name)
    assert not offenders


def test_project_is_self_contained() -> None:
    """No file cites a document outside the project (its own are README.md and docs/)."""
    cites = []
    for path in [*MODULES.values(), *ROOT.glob("tests/*.py"), *ROOT.glob("*.md"),
                 *ROOT.glob("docs/*.md")]:
        if re.search(r"DESIGN\.md", path.read_text()):
            cites.append(str(path.relative_to(ROOT)))
    cites = [c for c in cites if c != "tests/test_layout.py"]
    assert not cites


def test_rendering_backend_is_chosen_in_one_place() -> None:
    """Only ``biped_mj/__init__.py`` sets ``MUJOCO_GL``, and only with ``setdefault``."""
    setters = [name for name, path in MODULES.items()
               if re.search(r"environ(\[|\.setdefault\()\s*['\"]MUJOCO_GL", path.read_text())]
    assert setters == ["biped_mj"]
    assert "setdefault(\"MUJOCO_GL\"" in MODULES["biped_mj"].read_text()


def test_version_matches_pyproject() -> None:
    text = (ROOT / "pyproject.toml").read_text()
    assert re.search(r'^version = "([^"]+)"', text, re.M).group(1) == biped_mj.__version__


def test_kernel_cache_is_keyed_on_the_kernels_import_closure_only() -> None:
    """Editing a report, a figure or the CLI must not invalidate the compiled kernels; editing
    a kernel module or anything it imports at run time must."""
    from biped_mj import jit

    deps = {str(p.relative_to(ROOT)) for p in jit.kernel_dependencies()}
    for name in jit.KERNEL_MODULES:
        assert str(MODULES[name].relative_to(ROOT)) in deps
    assert "biped_mj/robot/model.py" in deps  # N_COORD is baked into the kernels
    for outside in ("biped_mj/analysis/report.py", "biped_mj/analysis/paper_figures.py",
                    "biped_mj/app/cli.py", "biped_mj/sim/rollout.py", "biped_mj/gait/optimize.py"):
        assert outside not in deps, outside
