"""C-space search figures (issue 6, partial): the two-link example of fig. 5.4 and a long
3-D corridor, seeded search against the plain wavefront in parallel steps and wall time."""

from __future__ import annotations

import numpy as np

from bench.common import Row, median_time


def run() -> list[Row]:
    from grasp_nodes.core.cspace.planar_demo import run_demo
    from grasp_nodes.core.cspace.search import seeded_search, wavefront

    demo = run_demo()
    rows = [Row("6", "fig. 5.4 two-link example: parallel steps, seeded (r=10, g=8)", float(demo.seeded.steps), "steps",
                "plain wavefront", float(demo.wavefront_steps), "report: ~4x here")]
    free = np.ones((64, 32, 32), dtype=bool)
    free[20, :, :28] = False
    free[40, :, 4:] = False
    s, g = (0, 0, 0), (60, 30, 30)
    sd, wf = seeded_search(free, s, g), wavefront(free, s, g)
    rows.append(Row("6", "64x32x32 grid with two walls: parallel steps, seeded", float(sd.steps), "steps",
                    "plain wavefront", float(wf.steps), "report: almost r = 10x for long paths"))
    t_sd = median_time(lambda: seeded_search(free, s, g), repeat=3)
    t_wf = median_time(lambda: wavefront(free, s, g), repeat=3)
    rows.append(Row("6", "64x32x32 grid with two walls: wall time, seeded search", t_sd * 1e3, "ms", "plain wavefront",
                    t_wf * 1e3, "(numpy on 2 cores)"))
    return rows
