"""Drake-free robot (URDF/SDF) scenes shared by every robot checker.

- :mod:`vcc_urdf.options`: :class:`RobotSceneOptions`, the one ``[scene]`` schema;
- :mod:`vcc_urdf.packages`: ``package://`` resolution;
- :mod:`vcc_urdf.joints`: welds, mimic joints, base link, DOF order and limits;
- :mod:`vcc_urdf.scene`: the ``robot`` scene backend and its picklable
  :class:`RobotSceneData`;
- :mod:`vcc_urdf.urdf`: :func:`load_urdf_model`, the vectorised URDF model of the
  ``pybullet`` and ``fcl`` checkers (and the sphere model);
- :mod:`vcc_urdf.robot_checker`: the checker base class those complete with their
  narrow phase.
"""
