"""The package layout as a specification, read from the source with ``ast`` (nothing imported).

gcs_hybrid is the ground station, its law and its simulator; sitl_plant is the real-time vehicle
built on gcs_hybrid.sim. The dependency goes one way; each sub-package says what it holds; each
class name means one thing; no class is too big to read.
"""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
GCS = ROOT / "gcs_hybrid"
PLANT = ROOT / "sitl_plant"

#: The modules allowed at gcs_hybrid's top level: the command line, the configuration, the
#: rotation algebra every package shares, the error hierarchy; everything else is in a
#: sub-package by concern.
TOP_LEVEL_MODULES = {"__init__", "cli", "config", "rotations", "errors"}

#: The most lines a class may span (its ``class`` line to its last line).
MAX_CLASS_LINES = 150


def _modules(*packages: Path) -> list[Path]:
    return sorted(p for package in packages for p in package.rglob("*.py"))


def _tree(path: Path) -> ast.Module:
    return ast.parse(path.read_text(encoding="utf-8"), filename=str(path))


def _name(path: Path) -> str:
    return str(path.relative_to(ROOT))


def _classes(*packages: Path) -> list[tuple[Path, ast.ClassDef]]:
    return [(path, node) for path in _modules(*packages) for node in ast.walk(_tree(path))
            if isinstance(node, ast.ClassDef)]


def _imported(tree: ast.Module) -> list[str]:
    names: list[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.append(node.module)
    return names


def _sub_packages() -> list[Path]:
    return sorted(d for d in GCS.iterdir() if d.is_dir() and any(d.rglob("*.py")))


def test_nothing_in_gcs_hybrid_imports_sitl_plant():
    offenders = [f"{_name(p)}: {m}" for p in _modules(GCS) for m in _imported(_tree(p))
                 if m == "sitl_plant" or m.startswith("sitl_plant.")]
    assert offenders == [], "gcs_hybrid must not import sitl_plant (it imports gcs_hybrid.sim)"


def test_no_class_name_is_defined_twice_across_gcs_hybrid_and_sitl_plant():
    where: dict[str, list[str]] = defaultdict(list)
    for path, node in _classes(GCS, PLANT):
        where[node.name].append(f"{_name(path)}:{node.lineno}")
    assert {name: at for name, at in where.items() if len(at) > 1} == {}


def test_every_sub_package_of_gcs_hybrid_has_a_docstring_saying_what_it_holds():
    undocumented = []
    for package in _sub_packages():
        init = package / "__init__.py"
        if not init.is_file() or not ast.get_docstring(_tree(init)):
            undocumented.append(_name(init))
    assert undocumented == []


def test_gcs_hybrid_top_level_holds_only_the_cli_config_rotations_and_errors():
    extra = sorted(p.stem for p in GCS.glob("*.py") if p.stem not in TOP_LEVEL_MODULES)
    assert extra == [], "move these into the sub-package of their concern"


def test_no_class_in_gcs_hybrid_or_sitl_plant_is_over_150_lines():
    long = {f"{_name(path)}:{node.lineno} {node.name}": node.end_lineno - node.lineno + 1
            for path, node in _classes(GCS, PLANT)
            if node.end_lineno - node.lineno + 1 > MAX_CLASS_LINES}
    assert long == {}
