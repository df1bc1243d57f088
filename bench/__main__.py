"""``python -m bench``: run every benchmark, print one table, write bench/RESULTS.md."""

from __future__ import annotations

import importlib
import platform
import sys
import time
from pathlib import Path

from bench.common import format_table

MODULES = ["bench.bench_platform", "bench.bench_stability", "bench.bench_feasibility", "bench.bench_approach",
           "bench.bench_cspace", "bench.bench_graph"]


def main() -> int:
    rows = []
    for name in MODULES:
        print(f"running {name} ...", file=sys.stderr, flush=True)
        t0 = time.perf_counter()
        rows.extend(importlib.import_module(name).run())
        print(f"  done in {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)
    table = format_table(rows)
    print(table)
    header = (f"Measured {time.strftime('%Y-%m-%d')} on {platform.machine()}, Python {platform.python_version()}, "
              f"{__import__('os').cpu_count()} cores, by `make bench`.\n\n")
    (Path(__file__).parent / "RESULTS.md").write_text("# Benchmark results\n\n" + header + table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
