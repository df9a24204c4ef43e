"""PyBullet backends: the ``pybullet`` checker for fixed-base URDF scenes."""
