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
        local = np.array([math.sin(phi) * math.cos(theta), math.sin(phi) * math.sin(theta), -math.cos(phi)])
        return self.T_world_wrist[:3, :3] @ local


def wrist_frame(robot: RobotModel, T_world_base: np.ndarray, q: np.ndarray) -> WristFrame:
    """The wrist coordinate system (4.1.1) and the hand cylinder radius at the final grasp q (15,)."""
    T = robot.fk(q)
    T_wb = T_world_base
    knuckles = np.array([(T_wb @ T[robot.link_index[f"{f}_link_1"]])[:3, 3] for f in FINGERS])
    tips = np.array([(T_wb @ T[robot.link_index[f"{f}_fingertip"]])[:3, 3] for f in FINGERS])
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
        r = self.frame.radius
        best = cap
        for _oid, N, off in self.parts:
            nd = N @ d
            gap = off + r - N @ self.origin  # >= 0 on the inner side of each grown face
            t_in, t_out = 0.0, cap
            ok = True
            for a, g in zip(nd, gap):
                if abs(a) < 1e-12:
                    if g < 0:
                        ok = False
                        break
                    continue
                t = g / a
                if a > 0:
                    t_out = min(t_out, t)
                else:
                    t_in = max(t_in, t)
            if ok and t_in <= t_out and t_out >= 0:
                best = min(best, max(t_in, 0.0))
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
            thetas = [0.0] if phi == 0 else np.arange(0.0, 2 * math.pi - 1e-9, step)
            best = None
            for theta in thetas:
                d = self.frame.direction(theta, phi)
                c = self.clear_distance_grown(d)
                if c >= self.length and (best is None or c > best[3]):
                    best = (float(theta), float(phi), d, c)
            if best is not None:
                return best
        return None

    def clear_map(self, step_deg: float = 5.0, max_phi_deg: float = 90.0, exact: bool = True):
        """Clear distances over the (theta, phi) grid: (thetas, phis, grown (P, T), exact (P, T) or None)."""
        step = math.radians(step_deg)
        thetas = np.arange(0.0, 2 * math.pi - 1e-9, step)
        phis = np.arange(0.0, math.radians(max_phi_deg) + 1e-9, step)
        grown = np.zeros((len(phis), len(thetas)))
        ex = np.zeros_like(grown)
        for i, phi in enumerate(phis):
            for j, theta in enumerate(thetas):
                d = self.frame.direction(theta, phi)
                grown[i, j] = self.clear_distance_grown(d)
                if exact:
                    ex[i, j] = self.clear_distance_exact(d)
        return thetas, phis, grown, ex if exact else None
