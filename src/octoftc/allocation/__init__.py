"""Allocator stages (``allocation.kind``) of the baselines: ``seqdesat`` (PX4) and ``wls``
(Paparazzi). Each module follows the allocator contract of :mod:`octoftc.sim.contracts`."""
