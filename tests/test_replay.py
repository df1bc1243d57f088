"""Golden bags replayed into the executor; an edited bag with a step in collision is caught."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
from conftest import REPO

from grasp_nodes.core.geometry import rot_x, transform

GOLDEN = sorted((REPO / "bags" / "golden").glob("*.mcap"))


def _run_pair(bag: Path, env) -> subprocess.CompletedProcess:
    exe = Path(sys.executable).parent / "grasp"
    player = subprocess.Popen([str(exe), "replay", str(bag), "--hold", "20"], env=env, cwd=REPO,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        return subprocess.run([str(exe), "execute", "--timeout", "30"], env=env, cwd=REPO, capture_output=True,
                              text=True, timeout=90)
    finally:
        player.terminate()
        player.wait(timeout=10)


def test_golden_bags_exist():
    assert GOLDEN, "bags/golden/ holds the plans replayed by these tests"


def test_golden_bags_replay_into_the_executor(ros_env):
    for bag in GOLDEN:
        result = _run_pair(bag, ros_env)
        assert result.returncode == 0, result.stdout + result.stderr
        assert "success" in result.stdout


def test_edited_bag_with_a_step_in_collision_is_reported(tmp_path, ros_env, robot):
    from grasp_nodes.bag import BagRecorder
    from grasp_nodes.replay import read_bag

    messages = read_bag(GOLDEN[0])
    bad_q = robot.full_q(robot.arm_ik(transform(rot_x(np.pi), [0.6, -0.3, 0.375]))[0])  # the wrist in the table
    k = None
    rec = BagRecorder(tmp_path / "edited.mcap")
    for topic, stamp, msg in messages:
        if topic.name == "/grasp/arm_path":
            k = len(msg.points) // 2
            msg.points[k].positions = [float(v) for v in bad_q]
        rec.write(topic, msg, stamp)
    rec.close()
    assert k is not None
    result = _run_pair(tmp_path / "edited.mcap", ros_env)
    assert result.returncode == 1
    assert f"step {k} (arm_path) is bad" in result.stdout and "table" in result.stdout
