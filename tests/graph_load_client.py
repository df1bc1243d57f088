"""A /plan_grasp client process for the load tests: issues calls (all at once or one after
another), waits for every answer with a timeout, and writes one JSON line per call.

    python tests/graph_load_client.py --calls 10 --concurrent --out result.json

With ``--ready R --go G`` it creates R once the service is found and calls only once G
exists: a load of several client processes then starts together, after they have started.

Each record: latency (s, from the call to its answer), answered (time.monotonic() at the
answer, the same clock in every process on Linux), error_code, and a digest of the plan
(contacts, final state, approach and arm path), so that the test can check every answer
against a reference plan.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import time

import numpy as np


def plan_digest(ans) -> str:
    """SHA-256 of the plan's numbers (not its timings or bag path)."""
    h = hashlib.sha256()
    for p in ans.contacts.poses:
        h.update(np.array([p.position.x, p.position.y, p.position.z, p.orientation.x, p.orientation.y,
                           p.orientation.z, p.orientation.w]).tobytes())
    h.update(np.asarray(ans.final_state.position, dtype=float).tobytes())
    for traj in (ans.approach, ans.arm_path):
        for pt in traj.points:
            h.update(np.asarray(pt.positions, dtype=float).tobytes())
    return h.hexdigest()


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--calls", type=int, default=1)
    ap.add_argument("--concurrent", action="store_true")
    ap.add_argument("--object", default="block_a")
    ap.add_argument("--budget", type=float, default=60.0)
    ap.add_argument("--timeout", type=float, default=300.0, help="s for all answers")
    ap.add_argument("--wait", type=float, default=90.0, help="s for the service to appear")
    ap.add_argument("--out", required=True)
    ap.add_argument("--ready", help="once the service is found, create this file and wait for --go before calling")
    ap.add_argument("--go", help="file whose appearance starts the calls (with --ready)")
    args = ap.parse_args()

    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from grasp_nodes import interfaces as ifc

    rclpy.init()
    node = rclpy.create_node(f"load_client_{os.getpid()}")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    cli = ifc.client(node, ifc.PLAN_GRASP)
    R = ifc.interface_class(ifc.PLAN_GRASP.type)
    records = []
    try:
        if not ifc.wait_for_server(cli, args.wait):
            print("/plan_grasp never appeared", file=sys.stderr)
            return 2
        if args.ready:
            # A load measures the graph serving calls, not this process starting: it says it is
            # ready and waits for the go, so that every client's calls start together.
            open(args.ready, "w").close()
            until = time.monotonic() + args.wait
            while args.go and not os.path.exists(args.go):
                if time.monotonic() > until:
                    print("no go signal", file=sys.stderr)
                    return 2
                time.sleep(0.01)
        deadline = time.monotonic() + args.timeout

        def wait_all(futures):
            while not all(f.done() for f, _ in futures) and time.monotonic() < deadline:
                # An answer wakes the wait at once; the timeout only bounds the deadline check.
                # (At 50 ms, five clients' idle wake-ups took a tenth of a core from the graph.)
                ex.spin_once(timeout_sec=1.0)
                for f, rec in futures:
                    if f.done() and "latency" not in rec:
                        rec["answered"] = time.monotonic()  # the system-wide clock: a load's last answer
                        rec["latency"] = rec["answered"] - rec.pop("sent")
                        ans = f.result()
                        rec.update(error_code=ans.error_code, message=ans.message, digest=plan_digest(ans))

        if args.concurrent:
            futures = []
            for _ in range(args.calls):
                rec = {"sent": time.monotonic()}
                futures.append((cli.call_async(R.Request(object_id=args.object, time_budget=args.budget)), rec))
            wait_all(futures)
            records = [rec for _, rec in futures]
        else:
            for _ in range(args.calls):
                rec = {"sent": time.monotonic()}
                wait_all([(cli.call_async(R.Request(object_id=args.object, time_budget=args.budget)), rec)])
                records.append(rec)
                if "latency" not in rec:
                    break
    finally:
        with open(args.out, "w") as f:
            json.dump([{k: v for k, v in r.items() if k != "sent"} for r in records], f)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0 if all("latency" in r for r in records) and len(records) == args.calls else 1


if __name__ == "__main__":
    sys.exit(main())
