"""The ``[scene]`` keys of a robot (URDF/SDF) scene: one schema for every robot checker
(``drake``, ``pybullet``, ``fcl``, the sphere model), read by the ``robot`` scene
backend (:mod:`vcc_urdf.scene`).

The checks that need no model (box shapes, one weld position per welded joint) run
when the options are built; the checks against the model (joint names, limits, mimic
joints, packages) run in :mod:`vcc_urdf.joints` and :mod:`vcc_urdf.packages`, once,
when the scene is loaded.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vcc_pipeline import ConfigError, param

__all__ = ["RobotSceneOptions", "box_transform"]


@dataclass(frozen=True)
class RobotSceneOptions:
    """The ``[scene]`` keys (besides ``file`` and ``backend``) of a robot scene."""

    robot_models: tuple[str, ...] = param(
        (),
        "names of the model instances that are the robot (their bodies are checked "
        "against everything else and each other); default: every model instance with a "
        "movable joint. A URDF holds one model (its <robot> name)",
    )
    base_link: str | None = param(
        None,
        "a link that must exist and be a root link (welded to the world); root links "
        "are welded to the world in any case, this only checks the name",
    )
    weld_joints: tuple[str, ...] = param(
        (),
        "revolute/prismatic joints to weld (removed from the DOFs) at weld_positions; "
        "welding a <mimic> leader welds its followers with it",
    )
    weld_positions: tuple[float, ...] | None = param(
        None,
        "positions of the welded joints, one per weld_joints entry (default 0, "
        "clipped to the joint's limits)",
    )
    lower: tuple[float, ...] | None = param(
        None, "joint lower limits overriding the file's, one per DOF (radians / metres)"
    )
    upper: tuple[float, ...] | None = param(None, "joint upper limits overriding the file's, one per DOF")
    boxes: tuple[tuple[float, ...], ...] = param(
        (),
        "extra obstacle boxes welded to the world, each [x, y, z, size_x, size_y, "
        "size_z] or [x, y, z, size_x, size_y, size_z, roll, pitch, yaw] (metres, radians)",
    )
    padding: float = param(0.0, "collision padding (metres) between the robot and the environment", ge=0)
    self_padding: float | None = param(None, "collision padding between robot links; default: padding", ge=0)
    package_paths: tuple[Path, ...] = param(
        (),
        "folders searched first for package://NAME/ (a folder holding a package.xml "
        "named NAME, a folder NAME, or a folder holding either)",
    )
    mesh_cache: Path | None = param(
        None,
        "folder for .obj conversions of .stl meshes (drake; default: user cache "
        "folder); the other checkers read meshes directly",
    )

    def __post_init__(self) -> None:
        for i, box in enumerate(self.boxes):
            if len(box) not in (6, 9) or min(box[3:6]) <= 0:
                raise ConfigError(
                    "each box is [x, y, z, size_x, size_y, size_z] (+ roll, pitch, yaw) with positive sizes",
                    key=f"scene.boxes[{i}]",
                    value=list(box),
                )
        if self.weld_positions is not None and len(self.weld_positions) != len(self.weld_joints):
            raise ConfigError(
                f"has {len(self.weld_positions)} entries for {len(self.weld_joints)} weld_joints",
                key="scene.weld_positions",
                value=list(self.weld_positions),
            )

    def weld_position(self, i: int) -> float:
        """The asked position of ``weld_joints[i]`` (before clipping)."""
        return 0.0 if self.weld_positions is None else float(self.weld_positions[i])

    @property
    def robot_padding(self) -> float:
        """The padding between two robot links."""
        return float(self.padding if self.self_padding is None else self.self_padding)


def box_transform(box) -> np.ndarray:
    """The (4, 4) pose of a ``[scene] boxes`` entry: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = (float(v) for v in (box[6:9] if len(box) == 9 else (0.0, 0.0, 0.0)))
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    T = np.eye(4)
    T[:3, :3] = [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
    T[:3, 3] = np.asarray(box[:3], dtype=float)
    return T
