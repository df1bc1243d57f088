"""`grasp batch` (issue 16): manifests, the same answers as `grasp plan`, resume, a worker
SIGKILLed mid-row, Ctrl-C, an unreachable cluster, and a two-node Ray cluster on this machine."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO, grasp_cmd
from test_plan_cli import _read_bag

from grasp_nodes.batch import ManifestError, read_manifest

DEFAULT = REPO / "config" / "scenes" / "default.yaml"
SCENES = REPO / "tests" / "scenes"


def _summary(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "summary.jsonl").read_text().splitlines()]


def _without_timings(plan: dict) -> dict:
    return {k: v for k, v in plan.items() if k != "timings"}


def _env() -> dict:
    return dict(os.environ, RAY_AUTH_MODE="disabled", PYTHONUNBUFFERED="1")


def test_manifest_rows_and_refusals(tmp_path):
    """JSON lines, YAML and a folder give rows; a malformed manifest is refused naming its line."""
    jl = tmp_path / "m.jsonl"
    jl.write_text('{"scene": "a.yaml", "object": "x", "faces": [0, 1, 2], "budget": 5}\n\n{"scene": "/abs/b.yaml", "id": "b"}\n')
    rows = read_manifest(jl)
    assert [(r.key, r.scene, r.object, r.faces, r.budget) for r in rows] == [
        ("00000_a_x", str(tmp_path / "a.yaml"), "x", (0, 1, 2), 5.0), ("b", "/abs/b.yaml", None, None, 30.0)]
    ym = tmp_path / "m.yaml"
    ym.write_text("- scene: a.yaml\n- {scene: b.yaml, budget: 2}\n")
    assert [r.budget for r in read_manifest(ym)] == [30.0, 2.0]
    for text, line, what in [('{"scene": "a.yaml"}\n{"scene": 3}\n', 2, "'scene'"),
                             ('{"scene": "a.yaml"}\nnot json\n', 2, "not JSON"),
                             ('{"scene": "a.yaml", "colour": 1}\n', 1, "unknown field"),
                             ('{"scene": "a.yaml", "budget": -1}\n', 1, "'budget'"),
                             ('{"scene": "a.yaml", "faces": [0, "x", 2]}\n', 1, "'faces'")]:
        jl.write_text(text)
        with pytest.raises(ManifestError, match=f"line {line}: .*{what}"):
            read_manifest(jl)
    ym.write_text("- scene: a.yaml\n- scene: b.yaml\n  budget: lots\n")
    with pytest.raises(ManifestError, match="line 2: 'budget'"):
        read_manifest(ym)
    folder = tmp_path / "scenes"
    folder.mkdir()
    (folder / "one.yaml").write_text(DEFAULT.read_text())
    (folder / "broken.yaml").write_text("objects: [")
    rows = read_manifest(folder)
    from grasp_nodes.core.robot import RobotModel
    from grasp_nodes.core.selection import hand_span
    from grasp_nodes.core.world import load_scene

    robot = RobotModel.cached()  # the graspable objects by hand: both sides under the hand's span
    scene = load_scene(DEFAULT, robot.lower, robot.upper)
    small = [o.id for o in scene.objects if sorted(np.ptp(o.solid.vertices, axis=0))[1] < hand_span(robot)]
    assert "table" not in small and "block_a" in small
    assert [(Path(r.scene).name, r.object) for r in rows] == [("broken.yaml", None)] + [("one.yaml", o) for o in small]
    r = grasp_cmd("batch", str(jl), "--out", str(tmp_path / "o"), timeout=60)
    assert r.returncode == 2 and "line 1" in r.stderr and r.stderr.count("\n") == 1 and not (tmp_path / "o").exists()


def test_unreachable_address_fails_within_seconds(tmp_path):
    m = tmp_path / "m.jsonl"
    m.write_text(json.dumps({"scene": str(DEFAULT)}) + "\n")
    t0 = time.monotonic()
    r = grasp_cmd("batch", str(m), "--out", str(tmp_path / "o"), "--address", "127.0.0.1:9", timeout=60, env=_env())
    assert r.returncode == 3 and "127.0.0.1:9" in r.stderr and time.monotonic() - t0 < 15, r.stderr


@pytest.mark.slow
def test_batch_gives_grasp_plans_answers_and_resumes(tmp_path):
    """Rows on several scenes (one with no plan, one naming a missing object): each row's JSON
    equals `grasp plan`'s apart from timings, each bag reads whole with rosbags, the bad row
    records exit 2's message, and a second run skips every row."""
    rows = [{"scene": str(DEFAULT), "object": "block_a"}, {"scene": str(DEFAULT), "object": "block_b"},
            {"scene": str(SCENES / "prism_ends.yaml")}, {"scene": str(SCENES / "near_edge.yaml")},
            {"scene": str(SCENES / "cage.yaml"), "budget": 3},
            {"scene": str(DEFAULT), "object": "nope", "id": "bad"}]
    m = tmp_path / "m.jsonl"
    m.write_text("".join(json.dumps(r) + "\n" for r in rows))
    out = tmp_path / "out"
    r = grasp_cmd("batch", str(m), "--out", str(out), "--workers", "2", timeout=600, env=_env())
    assert r.returncode == 1, r.stdout + r.stderr  # the cage and the bad row have no plan
    lines = {x["row"]: x for x in _summary(out)}
    assert len(lines) == len(rows) == len(_summary(out))
    assert lines["bad"]["outcome"] == "error" and lines["bad"]["code"] == -4 and "no object 'nope'" in lines["bad"]["message"]
    assert len({x["worker"] for x in lines.values()}) == 2
    for key, line in lines.items():
        if key == "bad":
            continue
        row = rows[int(key[:5])]
        args = ["plan", "--scene", row["scene"], "--json", str(tmp_path / f"{key}.json"), "--bag", str(tmp_path / f"{key}.mcap")]
        if "object" in row:
            args += ["--object", row["object"]]
        if "budget" in row:
            args += ["--budget", str(row["budget"])]
        grasp_cmd(*args, timeout=300)
        mine = json.loads((out / line["json"]).read_text())
        theirs = json.loads((tmp_path / f"{key}.json").read_text())
        if line["code"] == -6:
            # A spent budget: how far the walk got, and so the stage it stopped in, depends on
            # the machine's load (CI once saw the batch stop in the approach, the command in the wrist).
            assert mine["code"] == theirs["code"] == -6
            assert {mine["stage"], theirs["stage"]} <= {"contacts", "wrist", "approach", "path"}
        else:
            assert _without_timings(mine) == _without_timings(theirs), key
        assert "/grasp/result" in _read_bag(out / line["bag"])
    again = grasp_cmd("batch", str(m), "--out", str(out), timeout=300, env=_env())
    assert "6 skipped" in again.stdout and len(_summary(out)) == len(rows)


@pytest.mark.slow
def test_worker_killed_and_ctrl_c(tmp_path):
    """A worker SIGKILLed mid-row: its row is retried on a fresh worker and no row is lost;
    Ctrl-C stops the batch with exit 130 and a valid summary, and the next run finishes it.
    Every bag in the folder reads whole."""
    rows = [{"scene": str(SCENES / "cage.yaml"), "budget": 4, "id": f"cage{k}"} for k in range(6)]
    m = tmp_path / "m.jsonl"
    m.write_text("".join(json.dumps(r) + "\n" for r in rows))
    out = tmp_path / "out"
    exe = Path(sys.executable).parent / "grasp"
    proc = subprocess.Popen([str(exe), "batch", str(m), "--out", str(out), "--workers", "2"], env=_env(), cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        end = time.monotonic() + 120
        while time.monotonic() < end and not ((out / "summary.jsonl").is_file() and _summary(out)):
            time.sleep(0.2)
        victim = _summary(out)[0]["pid"]
        os.kill(victim, signal.SIGKILL)
        _, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
    lines = _summary(out)
    assert sorted(x["row"] for x in lines) == sorted(r["id"] for r in rows), err
    assert any(x["attempts"] == 2 for x in lines) and all(x["outcome"] != "error" for x in lines), lines
    assert victim not in {x["pid"] for x in lines[1:] if x["attempts"] == 2}

    # Ctrl-C in the middle of a second batch: exit 130, every line whole, the rest done next time
    rows2 = [{"scene": str(SCENES / "cage.yaml"), "budget": 4, "id": f"more{k}"} for k in range(6)]
    m.write_text("".join(json.dumps(r) + "\n" for r in rows + rows2))
    proc = subprocess.Popen([str(exe), "batch", str(m), "--out", str(out), "--workers", "2"], env=_env(), cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        end = time.monotonic() + 120
        while time.monotonic() < end and len(_summary(out)) < len(rows) + 1:
            time.sleep(0.2)
        proc.send_signal(signal.SIGINT)
        stdout, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130 and "interrupted" in stdout, err
    n_after = len(_summary(out))  # every line parses (json.loads above), none twice
    assert len(rows) < n_after < len(rows) + len(rows2) and len({x["row"] for x in _summary(out)}) == n_after
    r = grasp_cmd("batch", str(m), "--out", str(out), "--workers", "2", timeout=300, env=_env())
    assert f"{n_after} skipped" in r.stdout and len(_summary(out)) == len(rows) + len(rows2)
    for bag in (out / "rows").glob("*.mcap"):
        assert "/grasp/result" in _read_bag(bag), bag
    assert not list((out / "rows").glob(".*"))  # no partial bag or JSON left behind


@pytest.mark.slow
def test_two_node_cluster(tmp_path):
    """ray.cluster_utils.Cluster with two nodes on this machine: `grasp batch --address` runs
    rows on both nodes, each worker preparing its scenes itself."""
    code = f"""
import json, subprocess, sys
from ray.cluster_utils import Cluster
cluster = Cluster(initialize_head=True, head_node_args={{"num_cpus": 1}})
cluster.add_node(num_cpus=1)
cluster.wait_for_nodes()
try:
    r = subprocess.run([{str(Path(sys.executable).parent / "grasp")!r}, "batch", {str(tmp_path / "m.jsonl")!r}, "--out",
                        {str(tmp_path / "out")!r}, "--address", cluster.address, "--workers", "2"],
                       capture_output=True, text=True, timeout=400)
    print(json.dumps({{"rc": r.returncode, "err": r.stderr[-2000:]}}))
finally:
    cluster.shutdown()
"""
    rows = [{"scene": str(DEFAULT), "object": o, "id": f"{o}{k}"} for k in range(3) for o in ("block_a", "block_b")]
    (tmp_path / "m.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, env=_env(), cwd=REPO)
    got = json.loads(run.stdout.strip().splitlines()[-1])
    assert got["rc"] == 0, got["err"] + run.stderr[-2000:]
    lines = _summary(tmp_path / "out")
    assert len(lines) == len(rows) and all(x["outcome"] == "plan" for x in lines)
    assert len({x["node"] for x in lines}) == 2  # both nodes served rows
