"""Exact collision check of the joints-1-3 model with its payload (layer: core).

Links 1-3 with their own primitives, the wrist and hand as the payload sphere, against
every scene object, with FCL: the model the configuration-space map approximates, for
checking the map and for planners that sample (the OMPL benchmark).
"""

from __future__ import annotations

import fcl
import numpy as np

from ..collision import _fcl_primitive, fcl_geometry_of_object, fcl_transform
from ..robot import RobotModel
from ..world import Scene
from .puma_map import ARM_LINKS, payload_radius


class PayloadChecker:
    def __init__(self, robot: RobotModel, scene: Scene, radius: float | None = None):
        self.robot, self.scene = robot, scene
        self.T_world_base = scene.T_world_base
        self.radius = payload_radius(robot) if radius is None else radius
        self._prims = [(robot.link_index[link], p.T_link_shape, fcl.CollisionObject(_fcl_primitive(p.kind, p.dims)))
                       for link in ARM_LINKS for p in robot.collision[link]]
        self._prims.append((robot.link_index["link_5"], np.eye(4), fcl.CollisionObject(fcl.Sphere(self.radius))))
        self._objects = [fcl.CollisionObject(fcl_geometry_of_object(o)[0], fcl_transform(o.T_world_object))
                         for o in scene.objects]
        self._request = fcl.CollisionRequest()

    def in_collision(self, q3) -> bool:
        """Whether links 1-3 or the payload at joints q3 (3,) touch any object."""
        q = np.zeros(15)
        q[:3] = q3[:3]
        T = self.robot.fk(q)
        for li, T_ls, obj in self._prims:
            obj.setTransform(fcl_transform(self.T_world_base @ T[li] @ T_ls))
            for other in self._objects:
                if fcl.collide(obj, other, self._request, fcl.CollisionResult()):
                    return True
        return False
