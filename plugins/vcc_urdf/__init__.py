"""Drake-free URDF robot scenes shared by the ``pybullet`` and ``fcl`` checkers.

:mod:`vcc_urdf.urdf` reads a URDF scene (welds, limits, extra boxes, adjacency rule,
vectorised forward kinematics); :mod:`vcc_urdf.robot_checker` is the checker base
class (numpy broad phase, coarse-to-fine segments, parallel visibility graph) that each
backend completes with its narrow phase. Not a plugin itself: it declares no backend.
"""
