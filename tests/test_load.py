"""Load on the graph (issue 8, slow): 50 concurrent /plan_grasp calls from 5 client processes,
then 500 sequential calls with every node's memory measured.

Bounds (stated here, figures printed): every concurrent call answered, with the reference
plan, within CONCURRENT_BOUND_S; every node's resident memory grows by less than
MEMORY_GROWTH_BOUND_MB over the 500 calls (after a warm-up of WARMUP calls).
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO, plan_request, start_graph, walker_pids
from graph_load_client import plan_digest

pytestmark = pytest.mark.slow

CONCURRENT_BOUND_S = 120.0
MEMORY_GROWTH_BOUND_MB = 40.0
WARMUP = 20
CLIENT = Path(__file__).with_name("graph_load_client.py")


def _rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise AssertionError(f"no VmRSS for pid {pid}")


def _memory(procs) -> dict[str, float]:
    """Resident memory (MB) of every node's process and of each process it started (the
    planner's walkers, by start order), by name."""
    out = {}
    for name, p in procs.items():
        out[name] = _rss_mb(p.proc.pid)
        for k, child in enumerate(walker_pids(p.proc.pid)):
            out[f"{name} walker {k}"] = _rss_mb(child)
    return out


def _clients(env, n: int, calls: int, concurrent: bool, tmp_path: Path, timeout: float) -> list[dict]:
    procs, outs = [], []
    for k in range(n):
        out = tmp_path / f"client{k}.json"
        args = [sys.executable, str(CLIENT), "--calls", str(calls), "--out", str(out), "--timeout", str(timeout)]
        procs.append(subprocess.Popen(args + (["--concurrent"] if concurrent else []), env=env, cwd=REPO,
                                      stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True))
        outs.append(out)
    records = []
    for p, out in zip(procs, outs):
        text, _ = p.communicate(timeout=timeout + 60)
        assert p.returncode == 0, text
        records += json.loads(out.read_text())
    return records


def _report(title: str, records: list[dict], wall: float) -> str:
    lat = np.array([r["latency"] for r in records])
    line = (f"{title}: {len(records)} calls in {wall:.1f} s = {len(records) / wall:.2f} calls/s; latency p50 "
            f"{np.percentile(lat, 50):.2f} s, p95 {np.percentile(lat, 95):.2f} s, max {lat.max():.2f} s")
    print(line)
    return line


def test_fifty_concurrent_calls_then_five_hundred_in_a_row(graph, tmp_path, ros_env):
    procs, cli = start_graph(graph, tmp_path, bag_dir=str(tmp_path / "bags"))
    g = graph.client
    ref = g.call(cli, plan_request(object_id="block_a", time_budget=60.0), timeout=70.0)
    assert ref.error_code == 1, ref.message
    reference = plan_digest(ref)
    lines = []

    t0 = time.monotonic()
    records = _clients(ros_env, 5, 10, True, tmp_path, timeout=CONCURRENT_BOUND_S)
    lines.append(_report("50 concurrent calls from 5 processes", records, time.monotonic() - t0))
    assert len(records) == 50
    assert all(r["error_code"] == 1 and r["digest"] == reference for r in records), [
        r.get("message") for r in records if r["error_code"] != 1][:3]
    assert max(r["latency"] for r in records) < CONCURRENT_BOUND_S

    for _ in range(WARMUP):
        assert g.call(cli, plan_request(object_id="block_a", time_budget=60.0), timeout=70.0).error_code == 1
    before = _memory(procs)
    t0 = time.monotonic()
    records = _clients(ros_env, 1, 500, False, tmp_path, timeout=1500.0)
    lines.append(_report("500 sequential calls", records, time.monotonic() - t0))
    after = _memory(procs)
    assert after.keys() == before.keys()  # no walker died and was started again
    growth = {n: after[n] - before[n] for n in before}
    lines.append("resident memory (MB) before -> after 500 calls: " + ", ".join(
        f"{n} {before[n]:.0f} -> {after[n]:.0f}" for n in before))
    print(lines[-1])
    (REPO / "build").mkdir(exist_ok=True)
    (REPO / "build" / "load_figures.txt").write_text("\n".join(lines) + "\n")
    assert len(records) == 500 and all(r["error_code"] == 1 and r["digest"] == reference for r in records)
    assert all(p.alive() for p in procs.values())
    assert max(growth.values()) < MEMORY_GROWTH_BOUND_MB, growth
