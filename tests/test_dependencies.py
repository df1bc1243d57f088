"""Every module the package imports is installed by its runtime dependencies alone: the
standard library, grasp_msgs (built from msgs/), or a distribution that [project.dependencies]
pulls in, directly or through theirs (no extra needed).  Read from the source's import
statements and the installed distributions' metadata, not from the code under test."""

from __future__ import annotations

import ast
import re
import sys
import tomllib
from importlib import metadata

from conftest import REPO


def _imported_top_modules() -> dict[str, str]:
    """{top-level module: a file that imports it} over grasp_nodes/, absolute imports only."""
    found: dict[str, str] = {}
    for path in sorted((REPO / "grasp_nodes").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for n in names:
                found.setdefault(n.split(".")[0], str(path.relative_to(REPO)))
    return found


def _name(requirement: str) -> str:
    return re.split(r"[\s\[<>=!~;(]", requirement.strip(), maxsplit=1)[0].lower().replace("_", "-")


def _runtime_closure() -> set[str]:
    """Distribution names installed by [project.dependencies], transitively, without extras."""
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    todo = [_name(r) for r in project["dependencies"]]
    seen: set[str] = set()
    while todo:
        dist = todo.pop()
        if dist in seen:
            continue
        seen.add(dist)
        try:
            requires = metadata.requires(dist) or []
        except metadata.PackageNotFoundError:
            continue
        for r in requires:
            marker = r.split(";", 1)[1] if ";" in r else ""
            if "extra" in marker:
                continue  # only what an extra asks for
            todo.append(_name(r))
    return seen


def _owners_of_file(module: str) -> set[str]:
    """Distributions whose installed files hold a top-level ``module`` (a compiled one that
    packages_distributions misses)."""
    out = set()
    for dist in metadata.distributions():
        for f in dist.files or []:
            if len(f.parts) == 1 and f.name.split(".")[0] == module:
                out.add(dist.metadata["Name"].lower().replace("_", "-"))
    return out


def test_runtime_dependencies_cover_every_import():
    closure = _runtime_closure()
    providers = metadata.packages_distributions()
    missing = []
    for module, where in _imported_top_modules().items():
        if module in sys.stdlib_module_names or module in ("grasp_nodes", "grasp_msgs"):
            continue
        dists = {d.lower().replace("_", "-") for d in providers.get(module, [])} or _owners_of_file(module)
        if not dists & closure:
            missing.append(f"{module} (imported by {where}; installed by {sorted(dists) or 'nothing'})")
    assert not missing, "imports not covered by [project.dependencies]: " + "; ".join(missing)
    # and the extras stay extras: the checks and peers of the tests are not runtime needs
    assert not {"pytest", "rosbags", "roboticstoolbox-python", "ompl"} & closure
