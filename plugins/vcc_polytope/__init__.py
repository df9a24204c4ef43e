"""vcc_polytope: exact backends for spaces whose obstacles are convex polytopes.

- :mod:`vcc_polytope.scene`: the polytope scene file format (load, validate, clip);
- :mod:`vcc_polytope.checker`: :class:`PolytopeChecker`, exact point / segment /
  visibility-graph queries (visibility backend ``polytope``);
- :mod:`vcc_polytope.iris`: :class:`IrisInflator` (inflator backend ``iris``);
- :mod:`vcc_polytope.village`: the generator of the paper's Village scene;
- :mod:`vcc_polytope.plugin`: the ``vcc_register_backends`` hook.
"""

from .checker import PolytopeChecker
from .iris import IrisInflator, IrisParams, inflate_region
from .scene import Obstacle, PolytopeScene, load_scene, scene_from_dict

__all__ = [
    "PolytopeChecker",
    "IrisInflator",
    "IrisParams",
    "inflate_region",
    "Obstacle",
    "PolytopeScene",
    "load_scene",
    "scene_from_dict",
]
