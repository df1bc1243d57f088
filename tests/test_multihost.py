"""The graph split across hosts (issue 8, slow): the four stage nodes on one test host, the
planner and the caller on another, each a network namespace of this test's own joined by a
veth pair, discovery over UDP multicast, no shared memory.  The plan that comes back must be
the one `grasp plan` makes in one process, and the traffic must have crossed the link.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import REPO, grasp_cmd

from grasp_nodes.graph import stop_all

pytestmark = pytest.mark.slow

STAGES = ("contact_synthesizer", "wrist_feasibility", "approach_planner", "cspace_planner")


def _ip(*args: str) -> str:
    return subprocess.run(["ip", *args], check=True, capture_output=True, text=True, timeout=10).stdout


@pytest.fixture
def two_hosts():
    """Namespaces (stages, planner) with addresses 10.231.K.1 and .2 on a veth link."""
    if os.geteuid() != 0 or shutil.which("ip") is None:
        if os.environ.get("CI"):
            pytest.fail("the multi-host test needs root and iproute2 (ip netns) in CI")
        pytest.skip("needs root and iproute2 to make network namespaces")
    tag = os.getpid() % 10000
    k = os.getpid() % 250 + 1
    hosts = (f"gn_stages_{tag}", f"gn_planner_{tag}")
    links = (f"gna{tag}", f"gnb{tag}")
    made = []
    try:
        for h in hosts:
            _ip("netns", "add", h)
            made.append(h)
        _ip("link", "add", links[0], "type", "veth", "peer", "name", links[1])
        for h, link, addr in zip(hosts, links, (f"10.231.{k}.1/24", f"10.231.{k}.2/24")):
            _ip("link", "set", link, "netns", h)
            _ip("-n", h, "addr", "add", addr, "dev", link)
            _ip("-n", h, "link", "set", "lo", "up")
            _ip("-n", h, "link", "set", link, "up")
            _ip("-n", h, "route", "add", "224.0.0.0/4", "dev", link)  # discovery's multicast goes over the link
        yield hosts, links
    finally:
        for h in made:
            subprocess.run(["ip", "netns", "del", h], capture_output=True, timeout=10)


def _bytes(host: str, link: str) -> int:
    out = subprocess.run(["ip", "netns", "exec", host, "cat", f"/sys/class/net/{link}/statistics/tx_bytes"],
                         capture_output=True, text=True, timeout=10, check=True).stdout
    return int(out)


def test_a_plan_across_two_hosts(two_hosts, ros_env, tmp_path):
    hosts, links = two_hosts
    env = dict(ros_env)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"  # the default of a real deployment
    env["FASTDDS_BUILTIN_TRANSPORTS"] = "UDPv4"  # no shared memory between the "hosts"
    exe = str(Path(sys.executable).parent / "grasp")
    procs = []

    def on(host: str, *args: str) -> subprocess.Popen:
        p = subprocess.Popen(["ip", "netns", "exec", host, exe, *args], env=env, cwd=REPO, stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, text=True)
        procs.append(p)
        return p

    try:
        sent_before = _bytes(hosts[0], links[0])
        for name in STAGES:
            on(hosts[0], "node", name)
        on(hosts[1], "node", "grasp_planner", "--bag-dir", str(tmp_path / "bags"))
        out = tmp_path / "across.json"
        call = subprocess.run(["ip", "netns", "exec", hosts[1], exe, "call", "--object", "block_a", "--json", str(out),
                               "--wait", "120", "--budget", "90"], env=env, cwd=REPO, capture_output=True, text=True,
                              timeout=300)
        assert call.returncode == 0, call.stdout + call.stderr + "".join(
            p.stdout.read() if p.poll() is not None else "" for p in procs)
        across = json.loads(out.read_text())
        sent = _bytes(hosts[0], links[0]) - sent_before
    finally:
        stop_all(procs, 15)
    print(f"plan across two hosts: code {across['code']}, {sent} bytes sent over the veth by the stages' host, "
          f"total {across['timings']['total'] * 1000:.0f} ms")
    assert across["code"] == 1
    assert sent > 100_000, f"only {sent} bytes left the stages' host"  # the plan's stages answered over the link

    local = tmp_path / "local.json"
    r = grasp_cmd("plan", "--object", "block_a", "--bag", str(tmp_path / "local.mcap"), "--json", str(local), timeout=300)
    assert r.returncode == 0, r.stderr
    expected = json.loads(local.read_text())
    across.pop("timings")
    expected.pop("timings")
    assert across == expected
