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
    pts, names = robot_points(urdf, q, rng, n=150)
    W = pts @ scene.T_world_base[:3, :3].T + scene.T_world_base[:3, 3]
    names = np.array(names)
    hits = []
    for link in dict.fromkeys(names):
        mine = W[names == link]
        for obj in scene.objects:
            if (link, obj.id) in skip:
                continue
            if np.all(mine @ obj.solid.normals.T - obj.solid.offsets < -tol, axis=1).any():
                hits.append((link, obj.id))
    return hits


def box_signed_distance(points, size, T_world_box) -> np.ndarray:
    """Euclidean signed distance (N,) m from points (N, 3) to a box of ``size`` (3,) placed at
    ``T_world_box`` (4, 4): worked out in the box's frame, negative inside.  Exact near edges
    and corners, where the largest of the face-plane distances falls short of it."""
    T = np.asarray(T_world_box, float)
    q = (np.asarray(points, float) - T[:3, 3]) @ T[:3, :3]  # the points in the box's frame
    past = np.abs(q) - np.asarray(size, float) / 2  # (N, 3): how far past each pair of faces
    outside = np.linalg.norm(np.maximum(past, 0.0), axis=1)
    return np.where(past.max(axis=1) > 0, outside, past.max(axis=1))


def link_origins(urdf, q) -> np.ndarray:
    urdf.update_cfg(q)
    return np.array([urdf.get_transform(link.name, "base_link")[:3, 3] for link in urdf.robot.links])


def equilibrium_by_linprog(points, normals_in, mu, margin=0.99, sides=12):
    """Independent check: an LP (HiGHS) over 12-sided pyramids with their edges on cones of
    ``margin`` mu, so forces found lie strictly inside the real friction cones.

    Find forces f_i = sum_j w_ij g_ij, w >= 0, each finger's weights summing to >= 1,
    with zero total force and zero total torque about the origin.
    """
    import math

    from scipy.optimize import linprog

    cols, rows_sum = [], []
    for i, (p, n) in enumerate(zip(points, normals_in)):
        n = np.asarray(n, float) / np.linalg.norm(n)
        a = np.array([1.0, 0, 0]) if abs(n[0]) < 0.9 else np.array([0, 1.0, 0])
        u = np.cross(n, a)
        u /= np.linalg.norm(u)
        v = np.cross(n, u)
        for k in range(sides):
            ang = 2 * math.pi * k / sides
            g = n + margin * mu * (math.cos(ang) * u + math.sin(ang) * v)
            cols.append(np.r_[g, np.cross(p, g)])
            rows_sum.append(i)
    G = np.array(cols).T  # (6, K)
    A_ub = np.zeros((len(points), G.shape[1]))
    for j, i in enumerate(rows_sum):
        A_ub[i, j] = -1.0
    res = linprog(np.zeros(G.shape[1]), A_ub=A_ub, b_ub=-np.ones(len(points)), A_eq=G, b_eq=np.zeros(6),
                  bounds=(0, None), method="highs")
    return res.status == 0


class MeshTruth:
    """An object's true surface for independent checks: the raw triangles of its mesh file
    (every body, as shipped), placed in the world, queried with trimesh's proximity code.

    ``T_world_object`` (4, 4); ``scale`` a number or (3,).
    """

    def __init__(self, path, scale, T_world_object):
        import trimesh

        mesh = trimesh.load(str(path), force="mesh", process=True)
        mesh.merge_vertices(merge_tex=True, merge_norm=True)
        V = np.asarray(mesh.vertices) * np.asarray(scale, float)
        V = V @ T_world_object[:3, :3].T + T_world_object[:3, 3]
        self.mesh = trimesh.Trimesh(V, np.asarray(mesh.faces), process=False)
        self.bodies = [b for b in self.mesh.split(only_watertight=False)]
        self.lo, self.hi = self.mesh.bounds

    def distance(self, points):
        """(distance to the surface (N,), closest triangle (N,)) of points (N, 3)."""
        import trimesh

        _, d, tri = trimesh.proximity.closest_point(self.mesh, np.asarray(points, float))
        return d, tri

    def inside(self, points):
        """Whether each point (N, 3) lies inside any body of the object."""
        P = np.asarray(points, float)
        out = np.zeros(len(P), dtype=bool)
        box = np.all((P >= self.lo - 1e-9) & (P <= self.hi + 1e-9), axis=1)
        if box.any():
            for b in self.bodies:
                out[box] |= b.contains(P[box])
        return out

    def normal_error_deg(self, point, outward, radius=2e-4):
        return normal_cone_error_deg(self.mesh, point, outward, radius)


def normal_cone_error_deg(mesh, point, outward, radius=2e-4):
    """Angle (deg) between ``outward`` and the normal cone of a trimesh surface at ``point``:
    the cone spanned by the normals of every triangle within ``radius`` of the nearest."""
    import trimesh
    from scipy.optimize import nnls

    tris = mesh.triangles
    q = trimesh.triangles.closest_point(tris, np.repeat(np.asarray(point, float)[None], len(tris), axis=0))
    d = np.linalg.norm(q - point, axis=1)
    near = np.flatnonzero(d <= d.min() + radius)
    A = mesh.face_normals[near].T  # (3, K)
    w, _ = nnls(A, np.asarray(outward, float))
    best = A @ w
    if np.linalg.norm(best) < 1e-12:
        return 180.0
    c = float(np.clip(best @ outward / (np.linalg.norm(best) * np.linalg.norm(outward)), -1, 1))
    return float(np.degrees(np.arccos(c)))


def robot_points(urdf, q, rng, n=60):
    """Sampled surface points (M, 3) of every collision primitive of the robot at q, in the
    base frame, with the link name of each; yourdfpy FK."""
    urdf.update_cfg(q)
    pts, names = [], []
    for link in urdf.robot.links:
        T = urdf.get_transform(link.name, "base_link")
        for col in link.collisions:
            P = surface_points(col.geometry, rng, n) @ col.origin[:3, :3].T + col.origin[:3, 3]
            pts.append(P @ T[:3, :3].T + T[:3, 3])
            names += [link.name] * len(P)
    return np.vstack(pts), names


def densify(path, max_step=0.01):
    """Configurations (N, D) with more between them, no joint moving more than max_step rad."""
    path = np.atleast_2d(np.asarray(path, float))
    out = [path[0]]
    for a, b in zip(path[:-1], path[1:]):
        k = max(1, int(np.ceil(np.abs(b - a).max() / max_step)))
        out.extend(a + (b - a) * t for t in np.linspace(0, 1, k + 1)[1:])
    return np.array(out)
