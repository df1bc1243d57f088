"""Requests in flight together (issue 13): 50 concurrent /plan_grasp calls through the graph
with grasp_planner keeping one request in flight (before: each stage process idles while
another works) and with several (a pipeline: each stage works on a different request).
Every answer is checked against the plan of a lone request (the same digest).  The five
client processes start first and find the service; the clock (and the CPU count) starts
when they all send their calls."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from bench.common import Row
from grasp_nodes.graph import stop_all

ROOT = Path(__file__).resolve().parents[1]
GRAPH = ("contact_synthesizer", "wrist_feasibility", "approach_planner", "cspace_planner")
CLIENT = ROOT / "tests" / "graph_load_client.py"


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time (s) a live process has used, from /proc/<pid>/stat."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _load(in_flight: int, tmp: Path, domain: int) -> tuple[float, float, float, bool, float]:
    """(calls/s, p50 latency s, p95 latency s, every answer the lone request's plan, CPU
    seconds per call of the graph's five processes and the five client processes)."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    params = yaml.safe_load((ROOT / "config" / "nodes" / "grasp_planner.yaml").read_text())
    params["grasp_planner"]["ros__parameters"].update(max_in_flight=in_flight, bag_dir=str(tmp / "bags"))
    pfile = tmp / f"planner{in_flight}.yaml"
    pfile.write_text(yaml.safe_dump(params))
    exe = Path(sys.executable).parent / "grasp"
    procs = [subprocess.Popen([str(exe), "node", n], env=env, cwd=ROOT, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL) for n in GRAPH]
    procs.append(subprocess.Popen([str(exe), "node", "grasp_planner", "--params", str(pfile)], env=env, cwd=ROOT,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
    try:
        ref_out = tmp / f"ref{in_flight}.json"
        subprocess.run([sys.executable, str(CLIENT), "--calls", "1", "--out", str(ref_out), "--wait", "120"], env=env,
                       cwd=ROOT, check=True, timeout=300, capture_output=True)
        reference = json.loads(ref_out.read_text())[0]["digest"]
        outs, clients, ready = [], [], []
        go = tmp / f"go{in_flight}"
        for k in range(5):  # 5 processes x 10 calls, all at once
            out = tmp / f"load{in_flight}_{k}.json"
            ready.append(tmp / f"ready{in_flight}_{k}")
            clients.append(subprocess.Popen([sys.executable, str(CLIENT), "--calls", "10", "--concurrent", "--out",
                                             str(out), "--timeout", "600", "--ready", str(ready[-1]), "--go", str(go)],
                                            env=env, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
            outs.append(out)
        # The clock starts when every client has started and found the service (their imports
        # are not the graph's work), and the CPU counted is from then on too.
        until = time.monotonic() + 120
        while not all(r.exists() for r in ready):
            if time.monotonic() > until or any(c.poll() is not None for c in clients):
                raise RuntimeError("the load clients did not all start")
            time.sleep(0.02)
        client_cpu0 = sum(_cpu_seconds(c.pid) for c in clients)
        graph_cpu0 = sum(_cpu_seconds(p.pid) for p in procs)
        t0 = time.monotonic()
        go.touch()
        client_cpu = -client_cpu0
        for c in clients:
            _, status, usage = os.wait4(c.pid, 0)  # the client's own CPU time, as it ends
            c.returncode = os.waitstatus_to_exitcode(status)
            client_cpu += usage.ru_utime + usage.ru_stime
        wall = time.monotonic() - t0
        per_process = [_cpu_seconds(p.pid) for p in procs]
        graph_cpu = sum(per_process) - graph_cpu0
        print(f"  {in_flight} in flight: CPU s by process ({', '.join(GRAPH)}, grasp_planner): "
              + ", ".join(f"{c:.1f}" for c in per_process), file=sys.stderr)
        records = [r for out in outs for r in json.loads(out.read_text())]
        lat = np.array([r["latency"] for r in records])
        same = len(records) == 50 and all(r["error_code"] == 1 and r["digest"] == reference for r in records)
        n = max(1, len(records))
        print(f"  {in_flight} in flight: CPU per call {graph_cpu / n:.3f} s in the graph, {client_cpu / n:.3f} s in the "
              "clients", file=sys.stderr)
        return (len(records) / wall, float(np.percentile(lat, 50)), float(np.percentile(lat, 95)), same,
                (graph_cpu + client_cpu) / n)
    finally:
        stop_all(procs, 15)


def run() -> list[Row]:
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        one = _load(1, tmp, 93)
        print(f"  1 in flight: {one[0]:.2f} calls/s, p50 {one[1]:.1f} s, p95 {one[2]:.1f} s, same plans {one[3]}",
              file=sys.stderr)
        three = _load(3, tmp, 94)
        print(f"  3 in flight: {three[0]:.2f} calls/s, p50 {three[1]:.1f} s, p95 {three[2]:.1f} s, same plans "
              f"{three[3]}", file=sys.stderr)
    # On this machine's cores no pipeline can serve more calls per second than the cores
    # give CPU seconds per second over the CPU seconds one call costs (graph and clients).
    cores = os.cpu_count() or 1
    ceiling = cores / three[4]
    return [
        Row("13", f"50 concurrent calls through the graph, 3 requests in flight (answers unchanged: {three[3]})",
            three[0], "calls/s", "1 in flight (before)", one[0], ">= 1.8x", higher_is_better=True),
        Row("13", f"  CPU per call, graph and clients, 3 in flight ({one[4]:.3f} s with 1)", three[4], "s", "", None, ""),
        Row("13", f"  ceiling on {cores} cores ({cores} / CPU per call): "
            f"{ceiling / one[0]:.2f}x the calls/s of 1 in flight at most", ceiling, "calls/s", "1 in flight", one[0], "",
            higher_is_better=True),
        Row("13", "  latency p50 with 3 in flight", three[1], "s", "1 in flight p50", one[1], ""),
        Row("13", "  latency p95 with 3 in flight", three[2], "s", "1 in flight p95", one[2], ""),
    ]
