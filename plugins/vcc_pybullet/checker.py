"""The ``pybullet`` checker: PyBullet (DIRECT mode) narrow phase on a URDF scene.

The scene is read by :mod:`vcc_urdf.urdf` (the model shared with the ``fcl`` backend:
the same kinematics, DOF order, welds, limits, extra boxes and Drake's collision
filter), so the three robot checkers agree on what a configuration means. Each
collision geometry is one static PyBullet body (mass 0) in a physics client of its own
(``p.connect(p.DIRECT)``): ``GEOM_BOX``, ``GEOM_CYLINDER``, ``GEOM_SPHERE``,
``GEOM_CAPSULE`` (``height`` is the cylinder's length, as Drake's), and meshes
as ``GEOM_MESH`` built from the convex hull's vertices (a convex hull, as in Drake).
The numpy broad phase (:mod:`vcc_urdf.robot_checker`) picks the candidate pairs; for each
the two bodies are moved with ``resetBasePositionAndOrientation`` and
``getClosestPoints(a, b, distance=padding)`` decides: PyBullet also reports points at a
positive distance below the threshold, so a contact counts only at ``contactDistance
<= padding``. Worker processes (visibility graph) each connect their own client.
"""

from __future__ import annotations

import contextlib
import os

import numpy as np

from vcc_urdf.options import RobotSceneOptions
from vcc_urdf.robot_checker import RobotChecker
from vcc_urdf.urdf import Geometry

__all__ = ["PyBulletChecker", "import_pybullet", "quaternions"]


def import_pybullet():
    """``import pybullet`` with its "pybullet build time" banner (printed by the C
    extension on stdout) sent to stderr, so stdout stays clean (``vcc plugins --json``)."""
    import sys

    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    try:
        sys.stdout.flush()
        saved = os.dup(1)
    except (OSError, ValueError):
        import pybullet

        return pybullet
    try:
        os.dup2(2, 1)
        import pybullet
    finally:
        os.dup2(saved, 1)
        os.close(saved)
    return pybullet


def quaternions(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) in PyBullet's (x, y, z, w) order of rotations (..., 3, 3)."""
    m = R
    w = np.sqrt(np.maximum(0.0, 1 + m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2])) / 2
    x = np.sqrt(np.maximum(0.0, 1 + m[..., 0, 0] - m[..., 1, 1] - m[..., 2, 2])) / 2
    y = np.sqrt(np.maximum(0.0, 1 - m[..., 0, 0] + m[..., 1, 1] - m[..., 2, 2])) / 2
    z = np.sqrt(np.maximum(0.0, 1 - m[..., 0, 0] - m[..., 1, 1] + m[..., 2, 2])) / 2
    x = np.copysign(x, m[..., 2, 1] - m[..., 1, 2])
    y = np.copysign(y, m[..., 0, 2] - m[..., 2, 0])
    z = np.copysign(z, m[..., 1, 0] - m[..., 0, 1])
    q = np.stack([x, y, z, w], axis=-1)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


#: PyBullet's collision margin on GEOM_MESH convex hulls (metres), measured: a hull
#: reports distances 1 mm shorter than the true ones.
_HULL_MARGIN = 0.001


class PyBulletChecker(RobotChecker):
    """Collision queries on a URDF scene with PyBullet (one DIRECT client per checker)."""

    def __init__(
        self,
        scene,
        options: RobotSceneOptions | None = None,
        *,
        edge_step: float = 0.05,
        num_threads: int = 0,
        model=None,
    ) -> None:
        self._client = None
        super().__init__(scene, options, edge_step=edge_step, num_threads=num_threads, model=model)

    def _setup(self) -> None:
        p = import_pybullet()
        self._p = p
        self._client = p.connect(p.DIRECT)
        cid = self._client
        rest = self.model.geometry_poses(np.zeros((1, self.dimension)))[0]
        quat = quaternions(rest[:, :3, :3])
        self._bodies = []
        # PyBullet grows convex hulls by a collision margin (boxes, cylinders and spheres
        # keep their size); distances it reports are between the grown shapes.
        margin = np.array([_HULL_MARGIN if g.kind == "convex" else 0.0 for g in self.model.geometries])
        a, b = self._gpairs[:, 0], self._gpairs[:, 1]
        self._threshold = (self._gpad - margin[a] - margin[b]).tolist()
        for g, geo in enumerate(self.model.geometries):
            shape = self._shape(geo)
            body = p.createMultiBody(
                baseMass=0,
                baseCollisionShapeIndex=shape,
                basePosition=rest[g, :3, 3].tolist(),
                baseOrientation=quat[g].tolist(),
                physicsClientId=cid,
            )
            self._bodies.append(body)

    def _shape(self, g: Geometry) -> int:
        p, cid = self._p, self._client
        if g.kind == "box":
            return p.createCollisionShape(
                p.GEOM_BOX, halfExtents=[0.5 * s for s in g.size], physicsClientId=cid
            )
        if g.kind == "cylinder":
            return p.createCollisionShape(
                p.GEOM_CYLINDER, radius=g.size[0], height=g.size[1], physicsClientId=cid
            )
        if g.kind == "sphere":
            return p.createCollisionShape(p.GEOM_SPHERE, radius=g.size[0], physicsClientId=cid)
        if g.kind == "capsule":
            return p.createCollisionShape(
                p.GEOM_CAPSULE, radius=g.size[0], height=g.size[1], physicsClientId=cid
            )
        return p.createCollisionShape(p.GEOM_MESH, vertices=g.vertices.tolist(), physicsClientId=cid)

    def _narrow(self, poses, cfg, pair):
        p, cid = self._p, self._client
        reset, closest = p.resetBasePositionAndOrientation, p.getClosestPoints
        bodies = self._bodies
        static = self._static
        gpairs = self._gpairs
        gpad = self._gpad.tolist()
        threshold = self._threshold
        pos = poses[:, :, :3, 3]
        quat = quaternions(poses[:, :, :3, :3])
        hit = np.zeros(cfg.shape[0], dtype=bool)
        current = [-1] * len(bodies)
        done_cfg = -1
        for c, (n, k) in enumerate(zip(cfg.tolist(), pair.tolist())):
            if n == done_cfg:
                continue
            ga, gb = gpairs[k]
            for g in (ga, gb):
                if not static[g] and current[g] != n:
                    reset(bodies[g], pos[n, g].tolist(), quat[n, g].tolist(), physicsClientId=cid)
                    current[g] = n
            pad = gpad[k]
            points = closest(bodies[ga], bodies[gb], pad, physicsClientId=cid)
            if points and min(pt[8] for pt in points) <= threshold[k]:
                hit[c] = True
                done_cfg = n
        return hit

    def close(self) -> None:
        super().close()
        if self._client is not None:
            with contextlib.suppress(Exception):  # the client is gone already at exit
                self._p.disconnect(physicsClientId=self._client)
            self._client = None
