"""The ``spheres`` checker: robot links as enclosing spheres, numba kernels.

- :mod:`vcc_spheres.model`: sphere sets whose union contains each link's collision
  geometry (by construction), cached on disk, exportable as a URDF of spheres;
- :mod:`vcc_spheres.kernels`: numba kernels batched over configurations (forward
  kinematics, broad phase, sphere-obstacle and sphere-sphere tests, clearance,
  certified and sampled segments);
- :mod:`vcc_spheres.lanes`: point checks with configurations in SIMD lanes;
- :mod:`vcc_spheres.checker`: :class:`~vcc_spheres.checker.SphereChecker`;
- :mod:`vcc_spheres.plugin`: the ``spheres`` visibility backend.
"""
