"""``python -m bench``: run every benchmark, print one table, write bench/RESULTS.md.

Each module runs in a fresh interpreter (``python -m bench MODULE`` prints its rows as
JSON), so that no benchmark is timed in a heap and threads that the earlier ones left.
"""

from __future__ import annotations

import dataclasses
import importlib
import json
import platform
import subprocess
import sys
import time
from pathlib import Path

from bench.common import Row, format_table

MODULES = ["bench.bench_platform", "bench.bench_stability", "bench.bench_feasibility", "bench.bench_approach",
           "bench.bench_cspace", "bench.bench_graph", "bench.bench_walk", "bench.bench_pipeline", "bench.bench_batch",
           "bench.bench_meshes"]


def main() -> int:
    if len(sys.argv) == 2:  # one module, in this interpreter: its rows as JSON on stdout
        rows = importlib.import_module(sys.argv[1]).run()
        print(json.dumps([dataclasses.asdict(r) for r in rows]))
        return 0
    rows = []
    for name in MODULES:
        print(f"running {name} ...", file=sys.stderr, flush=True)
        t0 = time.perf_counter()
        out = subprocess.run([sys.executable, "-m", "bench", name], capture_output=True, text=True,
                             cwd=Path(__file__).resolve().parents[1])
        if out.returncode != 0:
            print(out.stdout + out.stderr, file=sys.stderr)
            return out.returncode
        rows.extend(Row(**r) for r in json.loads(out.stdout.strip().splitlines()[-1]))
        print(f"  done in {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)
    table = format_table(rows)
    print(table)
    header = (f"Measured {time.strftime('%Y-%m-%d')} on {platform.machine()}, Python {platform.python_version()}, "
              f"{__import__('os').cpu_count()} cores, by `make bench` (each module in a fresh interpreter).\n\n")
    (Path(__file__).parent / "RESULTS.md").write_text("# Benchmark results\n\n" + header + table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
