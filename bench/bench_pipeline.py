"""Requests in flight together (issue 13): 50 concurrent /plan_grasp calls through the graph
with grasp_planner keeping one request in flight (before: each stage process idles while
another works) and with several (a pipeline: each stage works on a different request, each
walk in a walker process of its own).  Every answer is checked against the plan of a lone
request (the same digest).  The five client processes start first and find the service;
the clock (and the CPU count) starts when they all send their calls.  The two loads run
PAIRS times, alternately (1, 3, 1, 3, ...): this machine's speed swings by a third within
minutes, and each figure is over all the runs of its load (calls over seconds, CPU over calls).
The rate's time runs from the calls to the last answer; the CPU and the cores' counts run on
until every client process has ended (a row gives the rate over that longer time too).
Beside the load's own CPU, each run reads from /proc/stat how long the machine's cores were
idle, how long the hypervisor gave them to other machines (steal), and how much of them other
work on the machine took: a run in a slow spell, or beside other work, says so."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from bench.common import Row
from grasp_nodes.graph import stop_all

ROOT = Path(__file__).resolve().parents[1]
GRAPH = ("contact_synthesizer", "wrist_feasibility", "approach_planner", "cspace_planner")
CLIENT = ROOT / "tests" / "graph_load_client.py"
PAIRS = 3  # alternated runs of each load (see the module's docstring)


def _stat(pid: int) -> tuple[float, int]:
    """(user + system CPU time (s), parent pid) of a live process, from /proc/<pid>/stat."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK"), int(fields[1])


def _cpu_seconds(pids: list[int]) -> list[float]:
    """CPU time (s) each live process of ``pids`` and its live descendants have used
    (grasp_planner's walker processes count as the planner's), from one pass over /proc."""
    children: dict[int, list[tuple[int, float]]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                cpu, parent = _stat(int(entry))
            except (OSError, ValueError, IndexError):
                continue  # gone meanwhile
            children.setdefault(parent, []).append((int(entry), cpu))
    out = []
    for pid in pids:
        total, todo = _stat(pid)[0], [pid]
        while todo:
            for child, cpu in children.get(todo.pop(), []):
                total += cpu
                todo.append(child)
        out.append(total)
    return out


def _machine_ticks() -> tuple[float, float, float]:
    """(idle, steal, all) CPU seconds of the whole machine since boot, summed over its cores,
    from the first line of /proc/stat (idle counts iowait too)."""
    fields = [int(x) for x in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    tick = os.sysconf("SC_CLK_TCK")
    return (fields[3] + fields[4]) / tick, fields[7] / tick, sum(fields[:8]) / tick


@dataclass
class Load:
    """One or more runs of the 50-call load: calls answered, wall seconds, latencies (s),
    whether every answer was the lone request's plan, CPU seconds of the graph's processes
    (with the planner's walkers) and the five client processes."""

    calls: int
    wall: float  # s from the calls to the last answer (the rate's time)
    latencies: np.ndarray
    same: bool
    cpu: float
    span: float = 0.0  # s from the calls until every client had ended (the CPU and the cores' counts' time)
    idle: float = 0.0  # CPU seconds the machine's cores spent idle during the run
    steal: float = 0.0  # CPU seconds the hypervisor gave to other machines during the run (steal)
    busy: float = 0.0  # CPU seconds the machine's cores were busy during the run, whatever ran

    def __add__(self, other: Load) -> Load:
        return Load(self.calls + other.calls, self.wall + other.wall, np.r_[self.latencies, other.latencies],
                    self.same and other.same, self.cpu + other.cpu, self.span + other.span, self.idle + other.idle,
                    self.steal + other.steal, self.busy + other.busy)

    @property
    def rate(self) -> float:
        return self.calls / self.wall

    @property
    def cpu_per_call(self) -> float:
        return self.cpu / max(1, self.calls)

    def latency(self, q: float) -> float:
        return float(np.percentile(self.latencies, q))


def _load(in_flight: int, tmp: Path, domain: int) -> Load:
    """One run of the load with ``in_flight`` requests in flight."""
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
        at_start = _cpu_seconds([c.pid for c in clients] + [p.pid for p in procs])  # one pass over /proc
        client_cpu0, start_cpu = sum(at_start[:len(clients)]), at_start[len(clients):]
        machine0 = _machine_ticks()
        t0 = time.monotonic()
        go.touch()
        client_cpu = -client_cpu0
        for c in clients:
            _, status, usage = os.wait4(c.pid, 0)  # the client's own CPU time, as it ends
            c.returncode = os.waitstatus_to_exitcode(status)
            client_cpu += usage.ru_utime + usage.ru_stime
        span = time.monotonic() - t0
        idle, steal, every = (b - a for a, b in zip(machine0, _machine_ticks()))
        used = [c - c0 for c, c0 in zip(_cpu_seconds([p.pid for p in procs]), start_cpu)]
        graph_cpu = sum(used)
        records = [r for out in outs for r in json.loads(out.read_text())]
        # The rate is over the time the graph served: until the last answer, not until the
        # last client process had shut ROS down and exited (0.15-0.2 s, the same in either
        # load, so a larger share of the shorter run's time).
        answered = [r["answered"] for r in records if "answered" in r]
        wall = max(answered) - t0 if len(answered) == len(records) == 50 else span
        print(f"  {in_flight} in flight: last answer {wall:.2f} s after the calls, the clients ended at {span:.2f} s",
              file=sys.stderr)
        print(f"  {in_flight} in flight: CPU ms a call by process ({', '.join(GRAPH)}, grasp_planner with its walkers): "
              + ", ".join(f"{1000 * c / max(1, len(records)):.0f}" for c in used), file=sys.stderr)
        lat = np.array([r["latency"] for r in records])
        same = len(records) == 50 and all(r["error_code"] == 1 and r["digest"] == reference for r in records)
        n = max(1, len(records))
        print(f"  {in_flight} in flight: CPU per call {graph_cpu / n:.3f} s in the graph, {client_cpu / n:.3f} s in the "
              "clients", file=sys.stderr)
        return Load(len(records), wall, lat, same, graph_cpu + client_cpu, span, idle, steal, every - idle - steal)
    finally:
        stop_all(procs, 15)


def run() -> list[Row]:
    runs: dict[int, list[Load]] = {1: [], 3: []}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for k, in_flight in enumerate((1, 3) * PAIRS):
            r = _load(in_flight, tmp, 93 + k)
            runs[in_flight].append(r)
            print(f"  {in_flight} in flight: {r.rate:.2f} calls/s, p50 {r.latency(50):.1f} s, p95 {r.latency(95):.1f} s, "
                  f"{r.cpu / r.span:.2f} cores busy ({r.idle / r.span:.2f} idle, {r.steal / r.span:.2f} stolen by the "
                  f"hypervisor, {max(0.0, r.busy - r.cpu) / r.span:.2f} other work), same plans {r.same}", file=sys.stderr)
    one, three = (sum(runs[n][1:], runs[n][0]) for n in (1, 3))
    # Each pair's own ratio too: how far the machine's swings move one pair's figure.
    pairs = ", ".join(f"{b.rate / a.rate:.2f}x" for a, b in zip(runs[1], runs[3]))
    # On this machine's cores no pipeline can serve more calls per second than the cores
    # give CPU seconds per second over the CPU seconds one call costs (graph and clients).
    cores = os.cpu_count() or 1
    ceiling = cores / three.cpu_per_call
    return [
        Row("13", f"50 concurrent calls through the graph, 3 requests in flight, {PAIRS} runs (pairs in turn: {pairs}; "
            f"answers unchanged: {three.same and one.same})", three.rate, "calls/s",
            f"1 in flight (before), {PAIRS} runs alternated", one.rate, ">= 1.8x", higher_is_better=True),
        Row("13", "  the same until every client had ended (the time measured before 2026-12-25), 3 in flight",
            three.calls / three.span, "calls/s", "1 in flight", one.calls / one.span, "", higher_is_better=True),
        Row("13", f"  cores busy, 3 in flight (of {cores}; {one.cpu / one.span:.2f} with 1)", three.cpu / three.span, "",
            "", None, ""),
        # What the load did not get of the cores: idle (the pipeline's gaps) or stolen by the
        # hypervisor for other machines (this machine's slow spells; no code change moves it).
        Row("13", f"  cores idle, 3 in flight (stolen by the hypervisor {three.steal / three.span:.2f}, other work "
            f"{max(0.0, three.busy - three.cpu) / three.span:.2f}; with 1 in flight {one.idle / one.span:.2f} idle, "
            f"{one.steal / one.span:.2f} stolen)", three.idle / three.span, "", "", None, ""),
        Row("13", f"  CPU per call, graph, walkers and clients, 3 in flight ({one.cpu_per_call:.3f} s with 1)",
            three.cpu_per_call, "s", "", None, ""),
        Row("13", f"  ceiling on {cores} cores ({cores} / CPU per call): "
            f"{ceiling / one.rate:.2f}x the calls/s of 1 in flight at most", ceiling, "calls/s", "1 in flight", one.rate,
            "", higher_is_better=True),
        Row("13", "  latency p50 with 3 in flight", three.latency(50), "s", "1 in flight p50", one.latency(50), ""),
        Row("13", "  latency p95 with 3 in flight", three.latency(95), "s", "1 in flight p95", one.latency(95), ""),
    ]
