"""python-fcl backends: the ``fcl`` checker (the URDF scene model and the checker base
it shares with the ``pybullet`` checker live in :mod:`vcc_urdf`)."""
