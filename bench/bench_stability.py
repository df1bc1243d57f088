"""Contact synthesizer figures (issue 3): all candidates for a box and a 20-face polyhedron,
and the exact focus point's gain over the report's approximation."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from bench.common import Row, median_time


def icosahedron(radius: float):
    from grasp_nodes.core.polyhedron import Polyhedron

    p = (1 + math.sqrt(5)) / 2
    V = np.array([[-1, p, 0], [1, p, 0], [-1, -p, 0], [1, -p, 0], [0, -1, p], [0, 1, p], [0, -1, -p], [0, 1, -p],
                  [p, 0, -1], [p, 0, 1], [-p, 0, -1], [-p, 0, 1]], float)
    V *= radius / np.linalg.norm(V[0])
    F = [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6],
         [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10],
         [8, 6, 7], [9, 8, 1]]
    return Polyhedron(V, F)


def _scene(objects: dict, friction=0.5):
    from grasp_nodes.core.world import Scene, SceneObject

    return Scene("bench", Path("bench.yaml"), friction, np.eye(4), np.zeros(6),
                 [SceneObject(k, "polyhedron", v, np.eye(4)) for k, v in objects.items()])


def _prism(outline, length):
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from shapes import prism

    return prism(outline, length)


def run() -> list[Row]:
    from grasp_nodes.core.files import DEFAULT_SCENE
    from grasp_nodes.core.robot import RobotModel
    from grasp_nodes.core.stability import synthesize
    from grasp_nodes.core.world import load_scene

    robot = RobotModel()
    r = robot.fingertip_radius
    scene = load_scene(DEFAULT_SCENE, robot.lower, robot.upper)
    box_t = median_time(lambda: synthesize(scene, "block_a", r), repeat=5)
    ico = _scene({"ico": icosahedron(0.04)})
    ico_t = median_time(lambda: synthesize(ico, "ico", r), repeat=3)
    n_box = len(synthesize(scene, "block_a", r).candidates)
    n_ico = len(synthesize(ico, "ico", r).candidates)

    # Exact focus vs the report's approximation, over the finite-focus candidates of the
    # test objects: every face triple of the convex triangle prism and of the V-notched
    # block, and 60 seeded triples of the icosahedron.
    from itertools import permutations

    rng = np.random.default_rng(5)
    tri = _scene({"o": _prism([(-0.03, 0), (0.03, 0), (0, 0.052)], 0.08)})
    notch = _scene({"o": _prism([(-0.05, 0), (0.05, 0), (0.05, 0.06), (0.03, 0.06), (0, 0.02), (-0.03, 0.06),
                                 (-0.05, 0.06)], 0.05)})
    ico_o = _scene({"o": icosahedron(0.04)})
    jobs = [(tri, t) for t in permutations(range(5), 3)] + [(notch, t) for t in permutations(range(9), 3)]
    jobs += [(ico_o, tuple(int(v) for v in rng.choice(20, 3, replace=False))) for _ in range(60)]
    pairs = []
    for sc, faces in jobs:
        res = synthesize(sc, "o", r, faces=faces)
        pairs += [(c.exact_smallest, c.approx_smallest) for c in res.candidates if c.exact_smallest is not None]
    ex = float(np.mean([p[0] for p in pairs])) if pairs else float("nan")
    ap = float(np.mean([p[1] for p in pairs])) if pairs else float("nan")
    return [
        Row("3", f"all candidates, box target (default scene, {n_box} returned)", box_t * 1e3, "ms", "target", 50.0,
            "< 50 ms"),
        Row("3", f"all candidates, 20-face icosahedron ({n_ico} returned)", ico_t * 1e3, "ms", "target", 500.0,
            "< 500 ms"),
        Row("3", f"smallest contact region, exact focus (mean of {len(pairs)} finite-focus candidates)", ex * 1e3, "mm",
            "report's approximate focus", ap * 1e3, "exact >= approx", higher_is_better=True),
    ]
