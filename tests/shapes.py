"""Test objects built in code (the report's representative shapes)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from grasp_nodes.core.polyhedron import Polyhedron, PolyhedronError
from grasp_nodes.core.world import Scene, SceneObject


def prism(outline_xz, length: float) -> Polyhedron:
    """Extrude a polygon in the xz-plane (counter-clockwise with x right, z up) along y."""
    P = np.asarray(outline_xz, dtype=float)
    n = len(P)
    front = [[x, -length / 2, z] for x, z in P]
    back = [[x, length / 2, z] for x, z in P]
    faces = [list(range(n))[::-1], list(range(n, 2 * n))]
    faces += [[i, (i + 1) % n, n + (i + 1) % n, n + i] for i in range(n)]
    poly = None
    try:
        poly = Polyhedron(np.array(front + back), faces)
    except PolyhedronError:
        faces = [f[::-1] for f in faces]
        poly = Polyhedron(np.array(front + back), faces)
    return poly


def box(size) -> Polyhedron:
    return Polyhedron.box(size)


def scene_of(objects: dict[str, Polyhedron], friction: float = 0.5, poses: dict | None = None) -> Scene:
    objs = [SceneObject(oid, "polyhedron", poly, (poses or {}).get(oid, np.eye(4))) for oid, poly in objects.items()]
    return Scene("test", Path("test.yaml"), friction, np.eye(4), np.zeros(6), objs)


def face_with_normal(poly: Polyhedron, n) -> int:
    """Index of the face whose outward normal is n."""
    k = int(np.argmax(poly.normals @ np.asarray(n, float)))
    assert np.allclose(poly.normals[k], np.asarray(n, float) / np.linalg.norm(n), atol=1e-9)
    return k
