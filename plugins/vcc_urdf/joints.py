"""The joint rules of a robot scene, checked once for every checker.

A :class:`JointInfo` table describes a model's joints independently of the library that
read it (the URDF reader here, Drake's plant for an SDF). On it:

- :func:`plan_welds`: the joints to weld and their positions. ``[scene] weld_joints``
  must name movable joints; a position is clipped to the joint's limits. A ``<mimic>``
  joint follows its leader: welding the leader welds the follower at ``multiplier *
  q + offset``; welding the follower alone, or leaving a mimic pair movable, is an error
  naming both joints (no robot checker couples two DOFs);
- :func:`check_base_link`: ``[scene] base_link`` names a link that is not the child of
  a movable joint;
- :func:`dof_order`: the movable joints in Drake's position order (depth first from
  the world, a link's child joints in file order);
- :func:`joint_limits`: the limits with ``[scene] lower`` / ``upper`` applied, one per
  DOF, finite, lower below upper.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vcc_pipeline import ConfigError, SceneError

__all__ = ["JointInfo", "Mimic", "plan_welds", "check_base_link", "dof_order", "joint_limits"]

MOVABLE = ("revolute", "continuous", "prismatic")


@dataclass(frozen=True)
class Mimic:
    """A ``<mimic joint=leader multiplier offset>`` element: q = multiplier q_leader + offset."""

    leader: str
    multiplier: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class JointInfo:
    """One joint: URDF ``kind`` (revolute, continuous, prismatic, fixed, or another name),
    its parent and child links, limits and mimic element."""

    name: str
    kind: str
    parent: str
    child: str
    lower: float = -np.inf
    upper: float = np.inf
    mimic: Mimic | None = None

    @property
    def movable(self) -> bool:
        return self.kind in MOVABLE


def _followers(joints: list[JointInfo]) -> dict[str, list[JointInfo]]:
    out: dict[str, list[JointInfo]] = {}
    for j in joints:
        if j.mimic is not None and j.movable:
            out.setdefault(j.mimic.leader, []).append(j)
    return out


def plan_welds(joints: list[JointInfo], options) -> dict[str, float]:
    """Joint name -> weld position for ``options.weld_joints`` and their mimic followers,
    in weld order. Raises :class:`ConfigError` naming the key (and both joints of a
    mimic pair)."""
    by_name = {j.name: j for j in joints}
    movable = [j.name for j in joints if j.movable]
    welds: dict[str, float] = {}
    for i, name in enumerate(options.weld_joints):
        joint = by_name.get(name)
        if joint is None:
            raise ConfigError(
                "no joint of that name in the model", key="scene.weld_joints", value=name, allowed=movable
            )
        if not joint.movable:
            raise ConfigError(
                f"is a {joint.kind} joint; only revolute and prismatic joints can be welded",
                key="scene.weld_joints",
                value=name,
                allowed=movable,
            )
        welds[name] = float(np.clip(options.weld_position(i), joint.lower, joint.upper))
    for leader, followers in _followers(joints).items():
        for f in followers:
            _weld_follower(f, leader, welds, by_name)
    return welds


def _weld_follower(f: JointInfo, leader: str, welds: dict[str, float], by_name) -> None:
    if leader not in by_name:
        raise SceneError(f"joint {f.name!r} mimics joint {leader!r}, which the model lacks")
    if leader not in welds:
        what = "is welded without its leader" if f.name in welds else "is movable"
        raise ConfigError(
            f"joint {f.name!r} mimics joint {leader!r} and {what}; the robot checkers do "
            f"not couple joints: weld the leader (weld_joints = [{leader!r}]) and its "
            "follower is welded with it",
            key="scene.weld_joints",
            value=sorted(welds),
        )
    q = f.mimic.multiplier * welds[leader] + f.mimic.offset
    if f.name in welds and abs(welds[f.name] - q) > 1e-9:
        raise ConfigError(
            f"joint {f.name!r} mimics joint {leader!r}: welded at {welds[f.name]}, it must "
            f"be at {q} ({f.mimic.multiplier} * {welds[leader]} + {f.mimic.offset}); leave "
            "it out and it is welded with its leader",
            key="scene.weld_positions",
        )
    if not f.lower - 1e-9 <= q <= f.upper + 1e-9:
        raise ConfigError(
            f"joint {f.name!r} mimics joint {leader!r}: at {leader!r} = {welds[leader]} it "
            f"would be at {q}, outside its limits [{f.lower}, {f.upper}]",
            key="scene.weld_positions",
        )
    welds[f.name] = float(q)


def check_base_link(joints: list[JointInfo], links: list[str], options) -> None:
    """``[scene] base_link`` exists and is not moved by a joint."""
    name = options.base_link
    if name is None:
        return
    if name not in links and name != "world":
        raise ConfigError(
            "no link of that name in the model", key="scene.base_link", value=name, allowed=links
        )
    welds = plan_welds(joints, options)
    for j in joints:
        if j.child == name and j.movable and j.name not in welds:
            raise ConfigError(
                "is the child of a movable joint, not the robot's base", key="scene.base_link", value=name
            )


def dof_order(joints: list[JointInfo], links: list[str], welded=()) -> list[JointInfo]:
    """The movable joints not in ``welded``, depth first from the roots (the world, then
    the other root links in file order), a link's child joints in file order."""
    children: dict[str, list[JointInfo]] = {}
    for j in joints:
        children.setdefault(j.parent, []).append(j)
    child_links = {j.child for j in joints}
    roots = (["world"] if "world" in links else []) + [
        name for name in links if name != "world" and name not in child_links
    ]
    out: list[JointInfo] = []
    stack = [j for r in reversed(roots) for j in reversed(children.get(r, []))]
    while stack:
        j = stack.pop()
        if j.movable and j.name not in welded:
            out.append(j)
        stack.extend(reversed(children.get(j.child, [])))
    return out


def joint_limits(file, dof_names: list[str], lower, upper, options, links=None):
    """The model's joint limits with ``[scene] lower / upper`` applied, checked: one
    entry per DOF, finite, lower below upper. Shared by every robot checker: each
    samples in the limits' box (and the sphere model bounds joint motion by them).
    ``links`` (the child link of each DOF) names the link of an unbounded joint."""
    n = len(dof_names)
    lower, upper = np.array(lower, dtype=float), np.array(upper, dtype=float)
    for key, given, target in (("lower", options.lower, lower), ("upper", options.upper, upper)):
        if given is not None:
            if len(given) != n:
                raise ConfigError(
                    f"has {len(given)} entries; the model has {n} DOFs ({', '.join(dof_names)})",
                    key=f"scene.{key}",
                    value=list(given),
                )
            target[:] = given
    bad = [i for i in range(n) if not (np.isfinite(lower[i]) and np.isfinite(upper[i]))]
    if bad:
        named = ", ".join(dof_names[i] + (f" (link {links[i]!r})" if links else "") for i in bad)
        raise SceneError(
            f"{file}: joint limits are unbounded for {named}; give them in the model or "
            "override them with [scene] lower / upper (keys scene.lower, scene.upper: one "
            f"value per DOF, {', '.join(dof_names)})"
        )
    if np.any(lower >= upper):
        i = int(np.flatnonzero(lower >= upper)[0])
        raise ConfigError(
            f"lower limit {lower[i]} is not below upper limit {upper[i]} for {dof_names[i]}",
            key="scene.lower" if options.lower is not None else "scene.upper",
        )
    return lower, upper
