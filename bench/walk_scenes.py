"""Scenes for the candidate walk (issue 13): objects a person grasps at once, placed where
the walk used to give up: prisms lying on a side, wedges, frustums, tall thin objects,
objects near the table's edge, between obstacles and at the edge of reach, and a few out
of reach, where the answer must be a quick, named "no plan".

``write_scenes(out, seed)`` writes one YAML file per scene (the config/scenes schema) and
returns their paths with what each one expects.  The placements are drawn from a seeded
generator, so a run is repeatable and a new seed gives scenes nobody tuned for.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

TABLE_TOP = 0.4  # m: the default scene's table (centre x 0.75, 0.6 x 1.0 m, top at z 0.4)
TABLE = {"id": "table", "shape": "box", "size": [0.6, 1.0, 0.05], "pose": {"xyz": [0.75, 0, 0.375], "rpy": [0, 0, 0]}}
START = [0, 1.5708, -1.5708, 0, 0, 0]


@dataclass
class WalkScene:
    name: str
    path: Path
    kind: str
    reachable: bool  # False: the target is placed beyond the arm's reach, the answer must be "no plan"


def prism(outline_xz, length: float) -> dict:
    """A polyhedron entry: the polygon (counter-clockwise in x right, z up) extruded along y."""
    P = [list(map(float, p)) for p in outline_xz]
    n = len(P)
    vertices = [[x, -length / 2, z] for x, z in P] + [[x, length / 2, z] for x, z in P]
    # Front cap (y = -l/2) faces -y: seen from -y the ccw (x, z) outline runs clockwise.
    faces = [list(range(n)), list(range(2 * n - 1, n - 1, -1))]
    faces += [[i, n + i, n + (i + 1) % n, (i + 1) % n] for i in range(n)]
    return {"shape": "polyhedron", "vertices": vertices, "faces": faces}


def frustum(sides: int, r_bottom: float, r_top: float, height: float) -> dict:
    """A right frustum of a regular polygon, standing on its larger base."""
    ang = [2 * math.pi * k / sides for k in range(sides)]
    vertices = [[r_bottom * math.cos(a), r_bottom * math.sin(a), 0.0] for a in ang]
    vertices += [[r_top * math.cos(a), r_top * math.sin(a), height] for a in ang]
    n = sides
    faces = [list(range(n - 1, -1, -1)), list(range(n, 2 * n))]
    faces += [[i, (i + 1) % n, n + (i + 1) % n, n + i] for i in range(n)]
    return {"shape": "polyhedron", "vertices": vertices, "faces": faces}


def box(size) -> dict:
    return {"shape": "box", "size": [float(s) for s in size]}


def _placed(entry: dict, oid: str, xy, yaw: float, z: float) -> dict:
    out = {"id": oid, **entry}
    out["pose"] = {"xyz": [round(float(xy[0]), 4), round(float(xy[1]), 4), round(float(z), 4)],
                   "rpy": [0, 0, round(float(yaw), 4)]}
    return out


def _scene(name: str, objects: list[dict], friction: float = 0.5) -> dict:
    return {"name": name, "friction": friction,
            "robot": {"base": {"xyz": [0, 0, 0], "rpy": [0, 0, 0]}, "start": START},
            "objects": [TABLE, *objects]}


def scene_specs(seed: int = 20261215):
    """(name, kind, reachable, scene dict) for every scene; the target is always ``target``."""
    rng = np.random.default_rng(seed)
    out = []

    def near(x0, x1, y=0.12):
        return rng.uniform(x0, x1), rng.uniform(-y, y), rng.uniform(-math.pi, math.pi)

    def side_box(k=0):
        x, y, yaw = rng.uniform(0.62, 0.72), rng.uniform(-0.3, -0.2) if k % 2 else rng.uniform(0.2, 0.3), rng.uniform(-1, 1)
        return _placed(box([0.05, 0.05, 0.1]), f"box_{k}", (x, y), yaw, TABLE_TOP + 0.05)

    for k in range(3):  # triangular prisms lying on a rectangular side
        s = rng.uniform(0.05, 0.07)
        obj = prism([(-s / 2, 0), (s / 2, 0), (0, s * math.sqrt(3) / 2)], rng.uniform(0.05, 0.08))
        x, y, yaw = near(0.52, 0.6)
        objects = [_placed(obj, "target", (x, y), yaw, TABLE_TOP), side_box()]
        out.append((f"prism_{k}", "prism on a side", True, _scene(f"prism_{k}", objects)))
    for k in range(2):  # wedges (right-triangle prisms)
        L, h = rng.uniform(0.05, 0.08), rng.uniform(0.03, 0.05)
        obj = prism([(0, 0), (L, 0), (0, h)], rng.uniform(0.04, 0.07))
        x, y, yaw = near(0.5, 0.62)
        out.append((f"wedge_{k}", "wedge", True, _scene(f"wedge_{k}", [_placed(obj, "target", (x - L / 2, y), yaw, TABLE_TOP)])))
    for k in range(3):  # tapered frustums
        r0 = rng.uniform(0.03, 0.04)
        obj = frustum(int(rng.integers(4, 7)), r0, r0 * rng.uniform(0.45, 0.7), rng.uniform(0.05, 0.07))
        x, y, yaw = near(0.52, 0.6)
        out.append((f"frustum_{k}", "frustum", True, _scene(f"frustum_{k}", [_placed(obj, "target", (x, y), yaw, TABLE_TOP), side_box()])))
    for k in range(2):  # tall thin boxes
        w, h = rng.uniform(0.02, 0.03), rng.uniform(0.1, 0.14)
        x, y, yaw = near(0.52, 0.65)
        objects = [_placed(box([w, w, h]), "target", (x, y), yaw, TABLE_TOP + h / 2)]
        out.append((f"tall_{k}", "tall thin", True, _scene(f"tall_{k}", objects)))
    for k in range(2):  # near the table's near edge (x 0.45)
        s = rng.uniform(0.04, 0.06)
        x, y, yaw = 0.45 + s / 2 + rng.uniform(0.002, 0.01), rng.uniform(-0.15, 0.15), rng.uniform(-0.3, 0.3)
        out.append((f"edge_{k}", "near the table edge", True,
                    _scene(f"edge_{k}", [_placed(box([s, s, 0.07]), "target", (x, y), yaw, TABLE_TOP + 0.035)])))
    for k in range(2):  # between obstacles, gaps 4-5 cm either side
        x, y = rng.uniform(0.55, 0.62), rng.uniform(-0.08, 0.08)
        gap = rng.uniform(0.04, 0.05)
        target = _placed(box([0.04, 0.04, 0.08]), "target", (x, y), 0.0, TABLE_TOP + 0.04)
        left = _placed(box([0.06, 0.04, 0.12]), "wall_left", (x, y + 0.02 + gap + 0.02), 0.0, TABLE_TOP + 0.06)
        right = _placed(box([0.06, 0.04, 0.12]), "wall_right", (x, y - 0.02 - gap - 0.02), 0.0, TABLE_TOP + 0.06)
        out.append((f"between_{k}", "between obstacles", True, _scene(f"between_{k}", [target, left, right])))
    for k in range(2):  # at the edge of reach
        x, y, yaw = rng.uniform(0.76, 0.8), rng.uniform(-0.1, 0.1), rng.uniform(-1, 1)
        out.append((f"reach_{k}", "edge of reach", True,
                    _scene(f"reach_{k}", [_placed(box([0.05, 0.05, 0.07]), "target", (x, y), yaw, TABLE_TOP + 0.035)])))
    for k in range(2):  # beyond reach, on a second table: the answer is a named "no plan" within 2 s
        x, y, yaw = rng.uniform(1.25, 1.4), rng.uniform(-0.3, 0.3), rng.uniform(-1, 1)
        far_table = {"id": "far_table", "shape": "box", "size": [0.4, 1.0, 0.05],
                     "pose": {"xyz": [1.35, 0, 0.375], "rpy": [0, 0, 0]}}
        out.append((f"far_{k}", "out of reach", False,
                    _scene(f"far_{k}", [far_table, _placed(box([0.05, 0.05, 0.07]), "target", (x, y), yaw, TABLE_TOP + 0.035)])))
    for k in range(1):  # just beyond reach, on the table's far edge: no quick bound, every way fails its tests
        x, y, yaw = rng.uniform(1.0, 1.03), rng.uniform(0.35, 0.45), rng.uniform(-1, 1)
        out.append((f"beyond_{k}", "just out of reach", False,
                    _scene(f"beyond_{k}", [_placed(box([0.04, 0.04, 0.05]), "target", (x, y), yaw, TABLE_TOP + 0.025)])))
    return out


def write_scenes(out: Path, seed: int = 20261215) -> list[WalkScene]:
    out.mkdir(parents=True, exist_ok=True)
    scenes = []
    for name, kind, reachable, data in scene_specs(seed):
        path = out / f"{name}.yaml"
        path.write_text(f"# {kind} (bench/walk_scenes.py, seed {seed})\n" + yaml.safe_dump(data, sort_keys=False))
        scenes.append(WalkScene(name, path, kind, reachable))
    return scenes
