"""Timing helpers and the benchmark table row."""

from __future__ import annotations

import statistics
import time
from dataclasses import dataclass


@dataclass
class Row:
    """One figure: ours against a peer or a reference measured in the same run."""

    issue: str
    figure: str
    ours: float
    unit: str
    peer: str
    peer_value: float | None
    target: str
    higher_is_better: bool = False

    @property
    def ratio(self) -> str:
        """How many times better ours is than the peer or reference (> 1 is better)."""
        if self.peer_value is None or self.ours == 0 or self.peer_value == 0:
            return ""
        r = self.ours / self.peer_value if self.higher_is_better else self.peer_value / self.ours
        return f"{r:.2f}x"


def median_time(fn, repeat: int = 7, number: int = 1) -> float:
    """Median over ``repeat`` runs of the mean time (s) of ``number`` calls of fn."""
    fn()  # warm caches and lazy imports
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        samples.append((time.perf_counter() - t0) / number)
    return statistics.median(samples)


def format_table(rows: list[Row]) -> str:
    head = "| issue | figure | ours | peer / reference | peer value | better by | target |\n|---|---|---|---|---|---|---|\n"
    body = "".join(
        f"| {r.issue} | {r.figure} | {r.ours:.4g} {r.unit} | {r.peer} | "
        f"{'' if r.peer_value is None else f'{r.peer_value:.4g} {r.unit}'} | {r.ratio} | {r.target} |\n" for r in rows)
    return head + body
