"""Shared fixtures: one robot model and the default scene per session, seeded RNGs."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


@pytest.fixture(scope="session")
def robot():
    from grasp_nodes.core.robot import RobotModel

    return RobotModel()


@pytest.fixture(scope="session")
def default_scene(robot):
    from grasp_nodes.core.paths import DEFAULT_SCENE
    from grasp_nodes.core.world import load_scene

    return load_scene(DEFAULT_SCENE, robot.lower, robot.upper)


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


def write_scene(tmp_path: Path, text: str, name: str = "scene.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.fixture(scope="session")
def ros_domain_id():
    """A ROS domain of our own for the whole test session (domain_coordinator hands it out)."""
    import domain_coordinator

    with domain_coordinator.domain_id() as domain:
        yield domain


@pytest.fixture
def ros_env(ros_domain_id):
    """Environment for graph tests: own domain, loopback discovery only."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(ros_domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)
    env["PYTHONUNBUFFERED"] = "1"
    old = {k: os.environ.get(k) for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")}
    os.environ.update({k: env[k] for k in old})
    yield env
    for k, v in old.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


def grasp_cmd(*args: str, env=None, timeout: float = 60.0) -> subprocess.CompletedProcess:
    """Run the installed ``grasp`` console script."""
    exe = Path(sys.executable).parent / "grasp"
    return subprocess.run([str(exe), *args], capture_output=True, text=True, timeout=timeout, env=env, cwd=REPO)
