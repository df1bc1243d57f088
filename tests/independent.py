"""Checks that share no code with the planner: yourdfpy's FK and the URDF's own primitives,
sampled and tested against the objects' face planes."""

from __future__ import annotations

import numpy as np


def surface_points(geom, rng, n=150):
    if geom.box is not None:
        size = np.array(geom.box.size)
        p = rng.uniform(-0.5, 0.5, (n, 3)) * size
        k = rng.integers(0, 3, n)
        p[np.arange(n), k] = np.sign(rng.uniform(-1, 1, n)) * size[k] / 2
        return p
    if geom.cylinder is not None:
        r, length = geom.cylinder.radius, geom.cylinder.length
        t = rng.uniform(0, 2 * np.pi, n)
        return np.stack([r * np.cos(t), r * np.sin(t), rng.uniform(-length / 2, length / 2, n)], axis=1)
    v = rng.normal(size=(n, 3))
    return geom.sphere.radius * v / np.linalg.norm(v, axis=1, keepdims=True)


def links_inside_objects(urdf, scene, q, rng, tol=5e-4, skip=()) -> list[tuple[str, str]]:
    """(link, object) pairs where a sampled surface point of the link lies inside a convex object."""
    urdf.update_cfg(q)
    hits = []
    for link in urdf.robot.links:
        T_wl = scene.T_world_base @ urdf.get_transform(link.name, "base_link")
        for col in link.collisions:
            P = surface_points(col.geometry, rng) @ col.origin[:3, :3].T + col.origin[:3, 3]
            W = P @ T_wl[:3, :3].T + T_wl[:3, 3]
            for obj in scene.objects:
                if (link.name, obj.id) in skip:
                    continue
                if np.all(W @ obj.solid.normals.T - obj.solid.offsets < -tol, axis=1).any():
                    hits.append((link.name, obj.id))
    return hits


def link_origins(urdf, q) -> np.ndarray:
    urdf.update_cfg(q)
    return np.array([urdf.get_transform(link.name, "base_link")[:3, 3] for link in urdf.robot.links])
