"""The ``fcl`` checker: python-fcl narrow phase on a URDF scene.

Every collision geometry of the scene (:mod:`vcc_urdf.urdf`) is one
``fcl.CollisionObject``: ``fcl.Box``, ``fcl.Cylinder``, ``fcl.Sphere``, ``fcl.Capsule``
(radius and the cylinder's length along z, as Drake's), and meshes as
``fcl.Convex`` of their convex hull (``mesh = "convex"``, Drake's collision geometry for
meshes, solid) or as an ``fcl.BVHModel`` of the hull's triangles (``mesh = "bvh"``:
surface only, a shape entirely inside another is not seen). Kinematics and the broad
phase are vectorised in numpy over the batch (:mod:`vcc_urdf.robot_checker`); each
candidate pair is tested with ``fcl.collide``, and with ``fcl.distance`` against the
pair's padding when it is positive.
"""

from __future__ import annotations

import numpy as np

from vcc_urdf.options import RobotSceneOptions
from vcc_urdf.robot_checker import RobotChecker
from vcc_urdf.urdf import Geometry

__all__ = ["FclChecker"]


class FclChecker(RobotChecker):
    """Collision queries on a URDF scene with python-fcl."""

    def __init__(
        self,
        scene,
        options: RobotSceneOptions | None = None,
        *,
        edge_step: float = 0.05,
        num_threads: int = 0,
        mesh: str = "convex",
        model=None,
    ) -> None:
        self.mesh = mesh
        super().__init__(scene, options, edge_step=edge_step, num_threads=num_threads, model=model)

    def rebuild_args(self) -> tuple:
        return (_FclFactory(self.mesh), self.scene, self.edge_step)

    def _setup(self) -> None:
        import fcl

        self._fcl = fcl
        self._objs = [fcl.CollisionObject(self._shape(g)) for g in self.model.geometries]
        rest = self.model.geometry_poses(np.zeros((1, self.dimension)))[0]
        for g, obj in enumerate(self._objs):
            obj.setTransform(fcl.Transform(rest[g, :3, :3], rest[g, :3, 3]))
        self._req = fcl.CollisionRequest()
        self._dreq = fcl.DistanceRequest()

    def _shape(self, g: Geometry):
        fcl = self._fcl
        if g.kind == "box":
            return fcl.Box(*g.size)
        if g.kind == "cylinder":
            return fcl.Cylinder(g.size[0], g.size[1])
        if g.kind == "sphere":
            return fcl.Sphere(g.size[0])
        if g.kind == "capsule":
            return fcl.Capsule(g.size[0], g.size[1])
        if self.mesh == "bvh":
            m = fcl.BVHModel()
            m.beginModel(g.vertices.shape[0], g.faces.shape[0])
            m.addSubModel(g.vertices, g.faces)
            m.endModel()
            return m
        faces = np.hstack([np.full((g.faces.shape[0], 1), 3), g.faces]).ravel()
        return fcl.Convex(g.vertices, g.faces.shape[0], faces)

    def _narrow(self, poses, cfg, pair):
        fcl = self._fcl
        Transform, collide, distance = fcl.Transform, fcl.collide, fcl.distance
        CollisionResult, DistanceResult = fcl.CollisionResult, fcl.DistanceResult
        objs, req, dreq = self._objs, self._req, self._dreq
        static = self._static
        gpairs = self._gpairs
        gpad = self._gpad
        R = poses[:, :, :3, :3]
        t = poses[:, :, :3, 3]
        hit = np.zeros(cfg.shape[0], dtype=bool)
        current = [-1] * len(objs)
        done_cfg = -1
        for c, (n, p) in enumerate(zip(cfg.tolist(), pair.tolist())):
            if n == done_cfg:
                continue
            ga, gb = gpairs[p]
            for g in (ga, gb):
                if not static[g] and current[g] != n:
                    objs[g].setTransform(Transform(R[n, g], t[n, g]))
                    current[g] = n
            if collide(objs[ga], objs[gb], req, CollisionResult()) > 0:
                hit[c] = True
                done_cfg = n
                continue
            pad = gpad[p]
            if pad > 0 and distance(objs[ga], objs[gb], dreq, DistanceResult()) <= pad:
                hit[c] = True
                done_cfg = n
        return hit


class _FclFactory:
    """Picklable constructor of an :class:`FclChecker` with a given mesh mode."""

    def __init__(self, mesh: str) -> None:
        self.mesh = mesh

    def __call__(self, scene, *, edge_step, num_threads):
        return FclChecker(scene, edge_step=edge_step, num_threads=num_threads, mesh=self.mesh)
