"""A clear approach direction for the hand (report 4.1) (layer: core).

The wrist coordinate system of the final grasp has its origin at the centre of the
fingers' first joints (the wrist point) and z towards the centre of the fingertip
centres' circle.  The hand sweeps a cylinder about z, of the radius of the hand's
outermost point, back from the wrist point along the approach.  Directions are
(theta, phi): phi the angle from the natural direction (straight back along the hand
axis, -z), theta the angle about it.

Two tests of a direction: the report's (objects grown along their face normals by
the cylinder radius, the cylinder shrunk to its axis: a ray against convex polytopes)
and an exact one (the cylinder itself against the objects, with FCL).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import fcl
import numpy as np

from ..certify import solid_hull_planes
from ..collision import fcl_geometry_of_object, fcl_transform
from ..geometry import transform
from ..robot import FINGERS, RobotModel
from ..world import Scene

APPROACH_DISTANCE = 0.14  # m; the report's 5.5 in


@dataclass
class WristFrame:
    """T_world_wrist (4, 4) of the final grasp and the hand cylinder's radius (m)."""

    T_world_wrist: np.ndarray
    radius: float

    def direction(self, theta: float, phi: float) -> np.ndarray:
        """World unit vector (3,) of the approach direction (from the grasp back to the start)."""
        return self.directions(np.array([theta]), phi)[0]

    def directions(self, thetas: np.ndarray, phi: float) -> np.ndarray:
        """World unit vectors (n, 3) of the approach directions (thetas (n,), phi), computed as
        one batch whether the search or a caller asks (the same bits either way)."""
        thetas = np.asarray(thetas, float)
        local = np.stack([math.sin(phi) * np.cos(thetas), math.sin(phi) * np.sin(thetas),
                          np.full(len(thetas), -math.cos(phi))], axis=1)
        return local @ self.T_world_wrist[:3, :3].T


def wrist_frame(robot: RobotModel, T_world_base: np.ndarray, q: np.ndarray) -> WristFrame:
    """The wrist coordinate system (4.1.1) and the hand cylinder radius at the final grasp q (15,)."""
    T = robot.fk(q)
    T_wb = T_world_base
    knuckles = np.array([(T_wb @ T[robot.link_index[f"{f}_link_1"]])[:3, 3] for f in FINGERS])
    tips = np.array([(T_wb @ T[i])[:3, 3] for i in robot.fingertip_link_indices])
    origin = knuckles.mean(axis=0)
    z = tips.mean(axis=0) - origin
    z /= np.linalg.norm(z)
    x = np.cross(z, [1.0, 0, 0] if abs(z[0]) < 0.9 else [0, 1.0, 0])
    x /= np.linalg.norm(x)
    T_ww = transform(np.column_stack([x, np.cross(z, x), z]), origin)
    radius = 0.0
    first = robot.link_names.index("palm")
    for link in robot.link_names[first:]:
        for p in robot.collision[link]:
            c = (T_wb @ T[robot.link_index[link]] @ p.T_link_shape)[:3, 3] - origin
            radius = max(radius, float(np.linalg.norm(c - (c @ z) * z)) + p.bounding_radius())
    return WristFrame(T_ww, radius)


def _convex_parts(scene: Scene):
    """(object id, normals (F, 3), offsets (F,)) of each object's convex hull in the world frame."""
    return [(o.id, *solid_hull_planes(o.solid)) for o in scene.objects]


class DirectionSearch:
    """Clear distances of the hand cylinder over (theta, phi), both ways, for one final grasp."""

    def __init__(self, scene: Scene, frame: WristFrame, length: float = APPROACH_DISTANCE):
        self.scene, self.frame, self.length = scene, frame, length
        self.parts = _convex_parts(scene)
        self.origin = frame.T_world_wrist[:3, 3].copy()
        self.moved_origin = False
        # 4.1.1: an origin inside a grown object moves to that object's nearest (grown) surface point.
        for _oid, N, off in self.parts:
            depth = off + frame.radius - N @ self.origin
            if np.all(depth > 0):
                k = int(np.argmin(depth))
                self.origin = self.origin + (depth[k] + 1e-6) * N[k]
                self.moved_origin = True
        self._cyl = fcl.CollisionObject(fcl.Cylinder(frame.radius, length))
        self._objs = [fcl.CollisionObject(fcl_geometry_of_object(o)[0], fcl_transform(o.T_world_object))
                      for o in scene.objects]

    def clear_distance_grown(self, d: np.ndarray, cap: float = 1.0) -> float:
        """Report's method: distance along the ray from the origin to the first grown polytope (cap if none)."""
        return float(self.clear_distances_grown(np.asarray(d, float)[None, :], cap)[0])

    def clear_distances_grown(self, D: np.ndarray, cap: float = 1.0) -> np.ndarray:
        """:meth:`clear_distance_grown` of each direction of D (n, 3) at once: (n,) m.

        Per grown polytope (faces N (F, 3), offsets off), the ray origin + t d is inside
        face f's half-space while t (N_f . d) <= off_f + r - N_f . origin; the ray is inside
        the polytope over [t_in, t_out], t_in the largest crossing of an entering face (and
        0), t_out the smallest of a leaving one (and cap).  A ray parallel to a face it is
        outside of never enters.  The first entry over all polytopes is the clear distance."""
        r = self.frame.radius
        best = np.full(len(D), float(cap))
        for _oid, N, off in self.parts:
            nd = D @ N.T  # (n, F)
            gap = off + r - N @ self.origin  # (F,), >= 0 on the inner side of each grown face
            parallel = np.abs(nd) < 1e-12
            with np.errstate(divide="ignore", invalid="ignore"):
                t = gap / np.where(parallel, 1.0, nd)
            t_out = np.minimum(cap, np.where(~parallel & (nd > 0), t, np.inf).min(axis=1))
            t_in = np.maximum(0.0, np.where(~parallel & (nd < 0), t, -np.inf).max(axis=1))
            ok = ~(parallel & (gap < 0)).any(axis=1) & (t_in <= t_out) & (t_out >= 0)
            best = np.where(ok, np.minimum(best, t_in), best)
        return best

    def cylinder_clear(self, d: np.ndarray, length: float | None = None) -> bool:
        """Exact: is the cylinder of ``length`` from the origin along d free of every object?"""
        L = self.length if length is None else length
        z = d / np.linalg.norm(d)
        x = np.cross(z, [1.0, 0, 0] if abs(z[0]) < 0.9 else [0, 1.0, 0])
        x /= np.linalg.norm(x)
        T = transform(np.column_stack([x, np.cross(z, x), z]), self.origin + z * L / 2)
        if L != self.length:
            obj = fcl.CollisionObject(fcl.Cylinder(self.frame.radius, L), fcl_transform(T))
        else:
            obj = self._cyl
            obj.setTransform(fcl_transform(T))
        req = fcl.CollisionRequest()
        return not any(fcl.collide(obj, o, req, fcl.CollisionResult()) for o in self._objs)

    def clear_distance_exact(self, d: np.ndarray, cap: float = 1.0, tol: float = 0.002) -> float:
        """Exact clear distance: the longest cylinder along d that is free (bisection)."""
        if self.cylinder_clear(d, cap):
            return cap
        lo, hi = 0.0, cap
        while hi - lo > tol:
            mid = (lo + hi) / 2
            if mid < 1e-4 or self.cylinder_clear(d, mid):
                lo = mid
            else:
                hi = mid
        return lo

    def search(self, step_deg: float = 5.0, max_phi_deg: float = 90.0):
        """From phi = 0 outwards: at the first phi with a direction whose grown clear distance
        reaches the approach length, the theta with the largest clear distance.
        Returns (theta, phi, direction (3,), clear distance) or None."""
        step = math.radians(step_deg)
        for phi in np.arange(0.0, math.radians(max_phi_deg) + 1e-9, step):
            thetas = np.zeros(1) if phi == 0 else np.arange(0.0, 2 * math.pi - 1e-9, step)
            D = self.frame.directions(thetas, phi)
            clear = self.clear_distances_grown(D)
            if (clear >= self.length).any():
                j = int(np.argmax(clear))  # the first of the largest, as theta runs up
                return float(thetas[j]), float(phi), D[j], float(clear[j])
        return None

    def clear_map(self, step_deg: float = 5.0, max_phi_deg: float = 90.0, exact: bool = True):
        """Clear distances over the (theta, phi) grid: (thetas, phis, grown (P, T), exact (P, T) or None)."""
        step = math.radians(step_deg)
        thetas = np.arange(0.0, 2 * math.pi - 1e-9, step)
        phis = np.arange(0.0, math.radians(max_phi_deg) + 1e-9, step)
        grown = np.zeros((len(phis), len(thetas)))
        ex = np.zeros_like(grown)
        for i, phi in enumerate(phis):
            D = self.frame.directions(thetas, phi)
            grown[i] = self.clear_distances_grown(D)
            if exact:
                ex[i] = [self.clear_distance_exact(d) for d in D]
        return thetas, phis, grown, ex if exact else None
