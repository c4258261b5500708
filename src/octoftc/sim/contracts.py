"""Stage contracts of the closed loop: the records that pass between stages, in units.

Every stage of :mod:`octoftc.sim.loop` reads and writes these records (NamedTuples of
arrays, so that the same code runs compiled and with ``NUMBA_DISABLE_JIT=1``). Scalars
that a stage changes live in length-1 arrays.

Stage order within one step of dt (docs/architecture.md):

    air -> sensors -> fdi -> guidance -> controller -> allocator -> actuators -> plant -> envelope

Controller kinds (``controller.kind``), FDI kinds (``fdi.kind``) and allocator kinds
(``allocation.kind``) are each one module with the same names (see
:mod:`octoftc.sim.registry`)::

    Config            pydantic model: the kind's parameter table (extra keys rejected)
    Params, State     NamedTuples: numbers/arrays the kernel reads; arrays it owns and updates
    build(config, vehicle, dt, B) -> Params   (Python, once per run)
    init_state(params) -> State               (Python; zeros / initial values)
    step(...)                                 (kernel; the signature of its stage below)

Controller step::

    step(params, state, t, dt, meas, ref, report, out) -> None

FDI step::

    step(params, state, t, dt, meas, u_cmd, report) -> None    (writes report, bumps its version)

Allocator step::

    step(params, state, report, cout, u_max, u_out, clip_count) -> int  (rotors at a bound)
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

#: Reference vector of the guidance stage (11,): p_d (3) NED [m], v_d (3) [m/s], a_d (3) [m/s^2],
#: psi_d [rad], psi-dot_d [rad/s].
REF_SIZE = 11
REF_POS, REF_VEL, REF_ACC, REF_PSI, REF_PSI_RATE = 0, 3, 6, 9, 10


class Measured(NamedTuple):
    """What the sensors give the flight controller (stage ``sensors``).

    x : (12,) measured state, order ``STATE_NAMES`` [rad, m/s, rad/s, m] (true state + noise, D4)
    rotor_rpm : (n,) ESC rotor-speed telemetry [rpm] (NaN where telemetry is off)
    u_last : (n,) the rotor commands Omega^2 [rpm^2] sent on the previous step
    gyro : (3,) raw gyroscope sample (body rates + bias + noise) [rad/s] (NaN without an ``[imu]``)
    accel : (3,) raw accelerometer sample, the specific force in body axes [m/s^2] (NaN without an ``[imu]``)
    current : (n,) ESC current telemetry [A] (NaN unless telemetry is on and the vehicle has a ``[motor]``)

    With ``[estimator] kind = "complementary"``, ``x`` is the estimate (octoftc.sensors). The three
    raw fields default to None only for records built by hand with three fields; the loop's
    (:func:`new_measured`) always has them.
    """

    x: np.ndarray
    rotor_rpm: np.ndarray
    u_last: np.ndarray
    gyro: np.ndarray = None
    accel: np.ndarray = None
    current: np.ndarray = None


class Report(NamedTuple):
    """The fault report (stage ``fdi``) that the controller and the allocator read.

    w : (n,) reported effectiveness in [0, 1] (0 = failed)
    mode : (1,) int64, one of MODE_FULL, MODE_NO_YAW, MODE_ROLL_ONLY, MODE_NONE (D8)
    axis : (2,) unit (p-dot, q-dot) axis kept in roll-only mode (D9)
    version : (1,) int64, incremented by the FDI stage every time w, mode or axis change
    w_hat : (n,) the estimator's raw estimate before the decision layer (= w for the oracle)
    design : (1,) int64, the healthy-set index of the reported set (bit i set when rotor i + 1 is
        reported with w > 0: :func:`octoftc.sim.design_table.set_index`), written by the loop's
        reconfiguration stage when the version changes once that set's designs are installed;
        kinds with per-set designs fly the slot it names (-1: none yet)
    """

    w: np.ndarray
    mode: np.ndarray
    axis: np.ndarray
    version: np.ndarray
    w_hat: np.ndarray
    design: np.ndarray


class ControllerOutput(NamedTuple):
    """What a controller demands of the allocator (stage ``controller``).

    wrench : (4,) (F_z [N] along body z, down positive, so hover is -m g; L, M, N [N m])
    priority : (4,) relative importance of the wrench rows (allocators that shed axes use it)
    zeta : (2,) matched terms (c1 q r, c2 p r) [rad/s^2] of eq. (10); only the paper's
        "blocks" allocator reads it (the wrench already contains them)
    att_d : (3,) attitude demand (phi_d, theta_d, psi_d) [rad], for the log and metrics
    diag : (5,) switching functions (s_phi, s_theta [rad/s], s_x, s_y, s_z [m/s]) or the
        controller's own tracking errors; logged, and its maxima go into the metrics
    """

    wrench: np.ndarray
    priority: np.ndarray
    zeta: np.ndarray
    att_d: np.ndarray
    diag: np.ndarray


def new_measured(n: int) -> Measured:
    return Measured(x=np.zeros(12), rotor_rpm=np.full(n, np.nan), u_last=np.zeros(n), gyro=np.full(3, np.nan),
                    accel=np.full(3, np.nan), current=np.full(n, np.nan))


def new_report(n: int) -> Report:
    return Report(w=np.ones(n), mode=np.zeros(1, np.int64), axis=np.array([1.0, 0.0]), version=np.zeros(1, np.int64),
                  w_hat=np.ones(n), design=np.full(1, -1, np.int64))


def new_controller_output() -> ControllerOutput:
    return ControllerOutput(wrench=np.zeros(4), priority=np.ones(4), zeta=np.zeros(2), att_d=np.zeros(3),
                            diag=np.zeros(5))
