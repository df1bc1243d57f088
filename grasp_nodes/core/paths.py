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
