"""Collision checking of the robot against the scene and itself, with python-fcl (layer: core).

Each robot link is a few primitives (box, cylinder, sphere).  A query computes FK
once, culls candidate pairs with bounding spheres against object boxes in numpy,
and asks FCL only about the pairs that survive.  Scene objects are FCL boxes,
convex hulls (``fcl.Convex``) or, for non-convex solids, triangle meshes
(``fcl.BVHModel``) with an inside test so a link swallowed whole is not missed.

Contacts report the robot link, what it touches, a world point, the unit normal
pointing from the other body towards the robot link (the direction that link
must move to separate), and the penetration depth in metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import fcl
import numpy as np

from .certify import FreeCertificate, solid_hull_planes
from .robot import FINGERS, HAND_ROOT_LINK, RobotModel
from .world import Scene, SceneObject

# Arm links the hand is checked against (links beyond joint 3 are too close to the
# wrist to meet the hand except through the wrist joints' own limits).
ARM_LINKS_CHECKED_AGAINST_HAND = ("base_link", "link_1", "link_2", "link_3")


@dataclass(frozen=True)
class Contact:
    """One contact: robot ``link`` touching ``other`` (an object id, or a link name when ``self_collision``).

    point (3,) and normal (3,) in the world frame; normal from ``other`` towards ``link``;
    depth >= 0 in metres.
    """

    link: str
    other: str
    point: np.ndarray
    normal: np.ndarray
    depth: float
    self_collision: bool = False


def fcl_transform(T: np.ndarray) -> fcl.Transform:
    """An FCL transform from a 4x4 matrix (rotation passed as a matrix: no quaternion order to get wrong)."""
    return fcl.Transform(T[:3, :3], T[:3, 3])


def fcl_geometry_of_object(obj: SceneObject) -> tuple[fcl.CollisionGeometry, bool]:
    """FCL geometry of a scene object in its own frame, and whether it is a solid FCL shape.

    A mesh's geometry is built once per solid and shared by every collision object made
    of it (the checkers, the approach's direction search): a query reads a geometry and
    never changes it, and a 20 000-triangle mesh's hierarchy took 22 ms to build, once per
    approach."""
    if obj.shape == "box":
        return fcl.Box(*np.asarray(obj.size, dtype=float)), True
    poly = obj.local
    cached = poly.__dict__.get("_fcl_geometry")
    if cached is not None:
        return cached
    if poly.is_convex():
        flat = []
        for f in poly.faces:
            flat.append(len(f))
            flat.extend(int(i) for i in f)
        cached = fcl.Convex(poly.vertices.copy(), len(poly.faces), np.array(flat, dtype=np.int64)), True
    else:
        model = fcl.BVHModel()
        tris = poly.triangles()
        model.beginModel(len(poly.vertices), len(tris))
        model.addSubModel(poly.vertices.copy(), tris.astype(np.int64))
        model.endModel()
        cached = model, False
    poly.__dict__["_fcl_geometry"] = cached
    return cached


def _fcl_primitive(kind: str, dims) -> fcl.CollisionGeometry:
    if kind == "box":
        return fcl.Box(*dims)
    if kind == "cylinder":
        return fcl.Cylinder(dims[0], dims[1])
    return fcl.Sphere(dims[0])


class CollisionChecker:
    """Queries of one robot in one scene.

    ``T_world_base`` comes from the scene.  All configurations are q (15,) rad.
    """

    def __init__(self, robot: RobotModel, scene: Scene):
        self.robot, self.scene = robot, scene
        self.T_world_base = scene.T_world_base
        prims = [p for link in robot.link_names for p in robot.collision[link]]
        self.prim_links = [p.link for p in prims]
        self._prim_link_idx = np.array([robot.link_index[p.link] for p in prims])
        self._T_link_prim = np.array([p.T_link_shape for p in prims])  # (P, 4, 4)
        self._prim_radius = np.array([p.bounding_radius() for p in prims])
        self._prim_obj = [fcl.CollisionObject(_fcl_primitive(p.kind, p.dims), fcl.Transform()) for p in prims]
        self._requests: dict[tuple[bool, int], fcl.CollisionRequest] = {}
        tips = {f"{f}_fingertip" for f in FINGERS}
        self._is_tip = np.array([p.link in tips for p in prims])
        self._tip_prims = np.nonzero(self._is_tip)[0]
        self.tip_links = [self.prim_links[i] for i in self._tip_prims]  # the fingertip spheres' links, in order
        self._tip_radii = np.array([float(prims[i].dims[0]) for i in self._tip_prims])

        self.object_ids = [o.id for o in scene.objects]
        self._obj = []
        self._obj_solid = []
        lo, hi = [], []
        for o in scene.objects:
            geom, solid = fcl_geometry_of_object(o)
            self._obj.append(fcl.CollisionObject(geom, fcl_transform(o.T_world_object)))
            self._obj_solid.append(solid)
            lo.append(o.solid.vertices.min(axis=0))
            hi.append(o.solid.vertices.max(axis=0))
        self._obj_lo = np.array(lo).reshape(-1, 3)
        self._obj_hi = np.array(hi).reshape(-1, 3)
        # and a bounding sphere of each (about its box's centre): for a round object it cuts
        # off the box's corners, where a finger near a sphere-like target often is
        self._obj_centre = (self._obj_lo + self._obj_hi) / 2
        self._obj_radius = np.array([np.linalg.norm(o.solid.vertices - c, axis=1).max()
                                     for o, c in zip(scene.objects, self._obj_centre)]).reshape(-1)
        self._self_pairs = self._self_collision_pairs()
        self.self_pair_joints = robot.joints_between([self.prim_links[i] for i in self._self_pairs[:, 0]],
                                                     [self.prim_links[j] for j in self._self_pairs[:, 1]])
        self._obj_hulls = [solid_hull_planes(o.solid) for o in scene.objects]
        self.certificate = FreeCertificate([(p.kind, p.dims) for p in prims], [o.solid.vertices for o in scene.objects],
                                           self._self_pairs, self._obj_hulls)

    def _self_collision_pairs(self) -> np.ndarray:
        """Primitive index pairs (K, 2) checked for self-collision.

        The hand against itself and against the arm links up to the forearm, for
        links not joined by a joint (adjacent links touch by construction).
        """
        hand = set(self.robot.link_names[self.robot.link_index[HAND_ROOT_LINK]:])
        arm_side = set(ARM_LINKS_CHECKED_AGAINST_HAND)
        pairs = []
        P = len(self.prim_links)
        for i in range(P):
            for j in range(i + 1, P):
                a, b = self.prim_links[i], self.prim_links[j]
                if a == b or frozenset((a, b)) in self.robot.adjacent_pairs:
                    continue
                if (a in hand and b in hand) or (a in hand and b in arm_side) or (b in hand and a in arm_side):
                    pairs.append((i, j))
        return np.array(pairs, dtype=int).reshape(-1, 2)

    # ------------------------------------------------------------ placing
    def primitive_poses(self, q: np.ndarray | None, T_links: np.ndarray | None = None) -> np.ndarray:
        """World poses (P, 4, 4) of every robot collision primitive at q (15,), or for the
        link poses ``T_links`` (L, 4, 4) in the base frame when given (q is then not used)."""
        if T_links is None:
            assert q is not None, "give q or T_links"
            T = self.robot.fk(q)
        else:
            T = T_links
        return self.T_world_base @ T[self._prim_link_idx] @ self._T_link_prim

    def _candidates(self, T_prims: np.ndarray) -> np.ndarray:
        """(primitive, object) index pairs whose bounding sphere meets both the object's box
        and its bounding sphere, (K, 2): the others cannot touch (nor hold the primitive's
        centre inside), so FCL need not be asked."""
        c = T_prims[:, None, :3, 3]  # (P, 1, 3)
        r = self._prim_radius[:, None, None]
        near = ((c + r >= self._obj_lo) & (c - r <= self._obj_hi)).all(axis=2)
        gap = np.sqrt(((c - self._obj_centre) ** 2).sum(axis=2))  # (P, K)
        near &= gap <= self._prim_radius[:, None] + self._obj_radius + 1e-9
        return np.argwhere(near)

    def _excused(self, target: str | None) -> int:
        """The index of the object whose fingertip contacts a query excuses (the target), or -1."""
        return self.object_ids.index(target) if target in self.object_ids else -1

    def _place(self, i: int, T_prim: np.ndarray, placed: set | None) -> fcl.CollisionObject:
        """Primitive i's FCL object at the world pose T_prim (4, 4); within one query
        (``placed``: the primitives put at their poses so far) each is placed once."""
        o = self._prim_obj[i]
        if placed is None or i not in placed:
            o.setTransform(fcl_transform(T_prim))
            if placed is not None:
                placed.add(i)
        return o

    def _request(self, want_contacts: bool, max_contacts: int) -> fcl.CollisionRequest:
        """The FCL request of a kind of query, made once (FCL only reads it)."""
        key = (want_contacts, max_contacts if want_contacts else 1)
        req = self._requests.get(key)
        if req is None:
            req = self._requests[key] = fcl.CollisionRequest(num_max_contacts=key[1], enable_contact=want_contacts)
        return req

    def _collide(self, i: int, T_prim: np.ndarray, obj: fcl.CollisionObject, want_contacts: bool, max_contacts: int = 4,
                 placed: set | None = None):
        o = self._place(i, T_prim, placed)
        res = fcl.CollisionResult()
        hit = fcl.collide(o, obj, self._request(want_contacts, max_contacts), res)
        return hit, res

    # ------------------------------------------------------------ queries
    def contacts(self, q: np.ndarray, target: str | None = None, include_self: bool = True,
                 T_links: np.ndarray | None = None) -> list[Contact]:
        """Every contact of the robot at q with the scene (and itself); ``T_links`` may pass
        an FK result already computed for q.

        With ``target``, fingertip contacts with that object are left out: a grasp
        touches its target by design; ask :meth:`fingertip_contacts` for them.
        """
        T_prims = self.primitive_poses(q, T_links)
        out: list[Contact] = []
        placed: set[int] = set()
        excused = self._excused(target)
        for i, k in self._candidates(T_prims).tolist():
            if k == excused and self._is_tip[i]:
                continue
            out.extend(self._object_contacts(i, k, T_prims[i], placed))
        if include_self:
            out.extend(self._self_contacts(T_prims, placed))
        return out

    def fingertip_gaps(self, q: np.ndarray, target: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Signed gaps (3,) m between the fingertip spheres at q and the target's surface
        (negative: the depth the sphere sinks in), with the nearest surface points (3, 3)
        and the unit directions (3, 3) from the surface out towards each centre.

        Exact: the radius against the point-triangle distance from the centre.  FCL's
        depth for a sphere against a mesh is that of one triangle it touches, which in a
        concave corner of a stepped mesh can be a tenth of the real one.
        """
        k = self.object_ids.index(target)
        solid = self.scene.objects[k].solid
        centres = self.primitive_poses(q)[self._tip_prims, :3, 3]
        nearest, dist = solid.closest_points(centres)
        sign = np.where(solid.contains(centres), -1.0, 1.0)
        away = (centres - nearest) / np.maximum(dist, 1e-12)[:, None] * sign[:, None]
        return sign * dist - self._tip_radii, nearest, away

    def fingertip_contacts(self, q: np.ndarray, target: str) -> list[Contact]:
        """Contacts of the fingertip spheres with the target object only, one per sphere
        in contact, with its exact depth (see :meth:`fingertip_gaps`)."""
        gaps, nearest, away = self.fingertip_gaps(q, target)
        return [Contact(link, target, nearest[j].copy(), away[j], float(-gaps[j]))
                for j, link in enumerate(self.tip_links) if gaps[j] < 0]

    def _object_contacts(self, i: int, k: int, T_prim: np.ndarray, placed: set | None = None) -> list[Contact]:
        hit, res = self._collide(i, T_prim, self._obj[k], True, placed=placed)
        link, oid = self.prim_links[i], self.object_ids[k]
        if hit:
            # FCL's normal points from the first object (the link) to the second; python-fcl
            # makes fresh arrays for each contact, so they are taken as they come.
            return [Contact(link, oid, c.pos, -c.normal, abs(c.penetration_depth)) for c in res.contacts]
        centre = T_prim[:3, 3]
        if self._may_swallow(k, centre):
            solid = self.scene.objects[k].solid
            if solid.contains(centre[None])[0]:
                # Swallowed whole by a non-convex solid (FCL's mesh is only a surface):
                # report the way out, towards the nearest surface point; the depth is
                # the centre's distance to it, a lower bound on the penetration.
                nearest, dist = solid.closest_points(centre[None])
                out_dir = (nearest[0] - centre) / max(dist[0], 1e-12)
                return [Contact(link, oid, centre.copy(), out_dir, float(dist[0]))]
        return []

    def hull_planes(self, object_id: str) -> tuple[np.ndarray, np.ndarray]:
        """Outward normals (F, 3) and offsets (F,) of an object's convex hull in the world
        (a convex object's own faces), as the certificate uses them."""
        return self._obj_hulls[self.object_ids.index(object_id)]

    def _may_swallow(self, k: int, centre: np.ndarray) -> bool:
        """Whether a primitive centred at ``centre`` (3,) that FCL finds clear of object k's
        surface may still lie inside it whole: only a non-convex object's mesh (FCL's is a
        surface) can, and only with the centre in its box and its convex hull (the winding
        number over every triangle is what the push-out paid for at each step of each link
        near the object)."""
        if self._obj_solid[k] or not (np.all(centre >= self._obj_lo[k]) and np.all(centre <= self._obj_hi[k])):
            return False
        normals, offsets = self._obj_hulls[k]
        return bool(np.all(normals @ centre <= offsets + 1e-9))

    def _self_contacts(self, T_prims: np.ndarray, placed: set | None = None) -> list[Contact]:
        pairs = self._self_pairs
        if len(pairs) == 0:
            return []
        c = T_prims[:, :3, 3]
        d = np.linalg.norm(c[pairs[:, 0]] - c[pairs[:, 1]], axis=1)
        near = pairs[d <= self._prim_radius[pairs[:, 0]] + self._prim_radius[pairs[:, 1]]]
        out = []
        placed = set() if placed is None else placed
        for i, j in near.tolist():
            other = self._place(j, T_prims[j], placed)
            hit, res = self._collide(i, T_prims[i], other, True, 1, placed)
            if hit:
                cc = res.contacts[0]
                out.append(Contact(self.prim_links[i], self.prim_links[j], np.array(cc.pos), -np.array(cc.normal),
                                   float(abs(cc.penetration_depth)), True))
        return out

    def in_collision(self, q: np.ndarray | None, target: str | None = None, include_self: bool = True,
                     T_links: np.ndarray | None = None) -> bool:
        """Fast yes/no: does the robot at q touch any object (or itself)?

        ``target`` excuses fingertip contacts with that object, as in :meth:`contacts`.
        """
        T_prims = self.primitive_poses(q, T_links)
        placed: set[int] = set()
        excused = self._excused(target)
        for i, k in self._candidates(T_prims).tolist():
            if k == excused and self._is_tip[i]:
                continue
            hit, _ = self._collide(i, T_prims[i], self._obj[k], False, placed=placed)
            if hit:
                return True
            if self._may_swallow(k, T_prims[i][:3, 3]) and self.scene.objects[k].solid.contains(T_prims[i][None, :3, 3])[0]:
                return True
        if include_self and self._self_contacts(T_prims, placed):
            return True
        return False

    def certified_clearance(self, Q: np.ndarray, target: str | None = None,
                            T_all: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Proved lower bounds on the robot's distance to the objects (B,) m and between the
        primitives of each self-collision pair (B, K) m (the pairs' moving joints are
        ``self_pair_joints``), for each configuration of Q (B, 15); <= 0 where no proof was
        found (core/certify.py; such configurations need FCL).  ``target`` excuses
        fingertip contacts with that object, as in :meth:`contacts`.  Pairs whose joints do
        not move in the batch (the fingers of a transit, say) are computed once."""
        Q = np.atleast_2d(Q)
        T_all = self.robot.fk_batch(Q) if T_all is None else T_all
        T_prims = self.T_world_base @ T_all[:, self._prim_link_idx] @ self._T_link_prim  # (B, P, 4, 4)
        excused = None
        if target is not None:
            excused = self._is_tip[:, None] & (np.array(self.object_ids) == target)[None, :]
        moving = np.ptp(Q, axis=0) > 0 if len(Q) > 1 else np.zeros(Q.shape[1], dtype=bool)
        constant = ~(self.self_pair_joints & moving).any(axis=1)  # pairs no moving joint separates
        return (self.certificate.object_clearance(T_prims, excused),
                self.certificate.self_clearance(T_prims, constant))

    def in_collision_batch(self, Q: np.ndarray, target: str | None = None, include_self: bool = True) -> np.ndarray:
        """Yes/no for each configuration of Q (B, 15); returns (B,) bool.

        FK runs once for the batch; configurations the vectorised certificate
        (core/certify.py) proves free skip FCL, the rest are checked one by one."""
        T_all = self.robot.fk_batch(Q)
        clear_obj, clear_self = self.certified_clearance(Q, target, T_all)
        unproved = np.nonzero((clear_obj <= 0.0) | ((clear_self.min(axis=1, initial=np.inf) <= 0.0) & include_self))[0]
        return self.groups_hit(T_all[unproved], unproved, len(Q), target, include_self)

    def groups_hit(self, T_all: np.ndarray, groups: np.ndarray, n_groups: int, target: str | None = None,
                   include_self: bool = True) -> np.ndarray:
        """(n_groups,) bool: whether FCL finds any configuration in each group (groups (B,) ints)
        in collision, given link poses T_all (B, L, 4, 4) (configurations the certificate has
        already left unproved); once one of a group collides, its others are skipped."""
        hit = np.zeros(n_groups, dtype=bool)
        for T, g in zip(T_all, groups):
            if not hit[g] and self.in_collision(None, target, include_self, T_links=T):
                hit[g] = True
        return hit
