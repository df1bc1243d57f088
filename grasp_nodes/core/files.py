"""Where the project's data files live (layer: core).

The package is installed in editable mode, so the repository's ``urdf/`` and
``config/`` sit beside the ``grasp_nodes`` package.  ``GRASP_NODES_ROOT`` overrides it.
"""

from __future__ import annotations

import os
from pathlib import Path

REPO_ROOT = Path(os.environ.get("GRASP_NODES_ROOT", Path(__file__).resolve().parents[2]))
DEFAULT_URDF = REPO_ROOT / "urdf" / "puma560_salisbury.urdf"
DEFAULT_ROBOT_CONFIG = REPO_ROOT / "config" / "robot.yaml"
SCENES_DIR = REPO_ROOT / "config" / "scenes"
DEFAULT_SCENE = SCENES_DIR / "default.yaml"
BAGS_DIR = REPO_ROOT / "bags"


def bag_file_in(folder: Path, name: str) -> Path:
    """The path of a requested bag ``name`` inside ``folder``; InvalidRequestError unless it is
    a plain new ``*.mcap`` file name there (no directories, no way out by '..', an absolute
    path or a symlink, nothing overwritten, no hidden names, which partial bags use)."""
    from .errors import InvalidRequestError

    if not isinstance(name, str) or not name or len(name) > 200 or "\0" in name:
        raise InvalidRequestError(f"bag_name must be a file name of 1 to 200 characters, got {name!r}")
    if "/" in name or "\\" in name or name in (".", "..") or Path(name).is_absolute():
        raise InvalidRequestError(f"bag_name {name!r} is not a plain file name: bags stay in the bag folder {folder}")
    if name.startswith(".") or not name.endswith(".mcap"):
        raise InvalidRequestError(f"bag_name {name!r} must end in .mcap and not start with '.'")
    path = Path(folder) / name
    if path.is_symlink() or path.exists():
        raise InvalidRequestError(f"bag_name {name!r} exists in {folder}; bags are never overwritten")
    if path.resolve().parent != Path(folder).resolve():
        raise InvalidRequestError(f"bag_name {name!r} leads out of the bag folder {folder}")
    return path
