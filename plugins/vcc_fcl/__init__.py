"""python-fcl backends: the ``fcl`` checker, and the Drake-free URDF scene model
(:mod:`vcc_fcl.urdf`) and robot-checker base (:mod:`vcc_fcl.robot_checker`) that the
``pybullet`` checker shares."""
