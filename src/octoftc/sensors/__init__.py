"""The realistic sensor stage (issue 22): IMU, position/velocity fixes, ESC current telemetry and
the state estimator (kind ``ideal`` or ``complementary``). docs/model.md, section 7.

The idealised vehicle of the paper (no ``[imu]``, ``[fixes]`` or ``[estimator]`` table) never
enters this package's kernels: the loop's sensors stage is then today's truth plus ``[noise]``.
"""
