"""The compact reference loop of issue 23: Case 1 (healthy) in one compiled function.

Issue 23 asks that the stage loop (:func:`octoftc.sim.loop.advance_one`) cost, per step of
Case 1, at most 1.3x (metrics only) and 1.5x (full log) of "a compact Numba implementation of
the paper's loop with wind and noise drawn beforehand", interleaved in the same run. This is
that implementation, kept in the tree (``benchmarks/bench_reference.py`` times it against the
stage loop; ``tests/benchmarks/test_reference_loop.py`` keeps it working; the numbers:
docs/benchmarks/reference_loop.md).

**One source of truth.** :func:`fly` writes no equation of its own: every step calls the
project's kernels, the same ones the stage loop calls, in the same order:

    wind (earth axes, drawn beforehand) rotated to body axes (dcm_body_from_earth)
    -> measured state = x + noise (drawn beforehand)
    -> guidance (scenarios.trajectory.reference)
    -> controller (control.smc.step: outer law, flatness map, inner law, yaw PID, integrators)
    -> allocator (allocation.pinv.step, kind joint: its matrix computed on the first step)
    -> motor lag (plant.dynamics.motor_lag_step)
    -> position-error metric -> plant (plant.dynamics.rk4_step)

and its inputs are the project's own: :func:`octoftc.sim.engine.prepare` gives the plant,
trajectory, controller and allocator parameters, the Dryden model and the noise sigmas of the
scenario, and the records (controller and allocator state, report, measurement, controller
output) are built by the same constructors the engine uses.

**What it leaves out, and why.** The stage architecture, which is what the comparison measures:
no typed lists of records and no context per kind (the records are arguments, borrowed as the
loop borrows them, :func:`octoftc._numba.borrowed`), no fault stage, no FDI (the report is fixed
at w = 1 and its mode decided once before the flight), no reconfiguration check, no ESC
telemetry, no IMU or estimator, no log, no envelope (divergence) checks, and of the books only
the position-error accumulators (steps after the climb, sum of squares, maximum). The random
inputs are drawn before the flight into arrays read per step: the Dryden output
(:func:`octoftc.environment.dryden.simulate_dryden`, the same stationary start and steps as the
loop's ``dryden_step``) and the noise ``sigma * N(0, 1)`` (12 per step).

**The same flight.** The draws come from the generators the engine seeds
(``SeedSequence(seed).spawn(3)``: noise, wind, telemetry), in the order the loop draws them, and
every kernel runs in the loop's order, so for Case 1 the reference flies the stage loop's flight:
its position RMS after the climb equals the stage loop's (``simulate(builtin_scenario("case1"))``,
seed 1, 65 s: 0.019740 m in both, bit for bit on the sources of b0d5b8e; max 0.0407 m). A change of the
floating-point order in either may move the last digits; tests/benchmarks/test_reference_loop.py
checks 1e-6 on a 12-s flight. Differences that remain by construction: it does not stop on a divergence (the stage loop
ends the run there), and it reports no metric but the position error.

Compiled with ``numba.njit(cache=True, error_model="numpy")``: the error model of the project's
kernels (:mod:`octoftc._numba`), which the inlined controller and allocator steps take from the
function they are inlined into. Its disk cache lives in octoftc's cache folder, which is named
after a digest of octoftc's sources, so an edit of an inlined kernel in ``src`` starts afresh.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from octoftc._numba import borrowed
from octoftc.allocation import pinv
from octoftc.allocation.modes import decide_mode
from octoftc.control import smc
from octoftc.environment.dryden import simulate_dryden
from octoftc.plant.dynamics import dcm_body_from_earth, motor_lag_step, rk4_step, rk4_work
from octoftc.scenarios.trajectory import reference
from octoftc.sim.contracts import new_controller_output, new_measured, new_report
from octoftc.sim.engine import prepare

#: acc (3,): steps after the climb, sum of squared position errors [m^2], largest error [m].
ACC_N, ACC_SQ, ACC_MAX = range(3)


@numba.njit(cache=True, error_model="numpy")
def fly(n_steps, dt, t_after, u_max, P, T, cp, cs, ap, as_, report, meas, cout, wind_e, noise, x, speed_rpm,
        work, acc, scratch):
    """Fly ``n_steps`` steps of dt from state ``x`` (12,), updated in place; returns the steps flown.

    wind_e (>= n_steps, 6): the Dryden output in earth axes, row k at t = k dt; noise
    (>= n_steps, 12): the measurement noise sigma * N(0, 1) of step k. speed_rpm (n,): motor
    speeds (the lag's state); acc (3,): the position-error accumulators (ACC_*), added to.
    scratch: the arrays of :func:`new_scratch`. The records are those of :class:`Reference`;
    the controller and allocator states change.

    Every array is borrowed (:func:`octoftc._numba.borrowed`, as the stage loop borrows its
    context; the caller owns them for the whole call): an array with a reference count of its
    own pays an atomic increment and decrement wherever a kernel binds or slices it (the
    controller's sub-kernels take slices of the reference), a cost the stage loop avoids the
    same way (not measurable above this machine's noise here).
    """
    P = borrowed(P)
    cp = borrowed(cp)
    cs = borrowed(cs)
    ap = borrowed(ap)
    as_ = borrowed(as_)
    report = borrowed(report)
    meas = borrowed(meas)
    cout = borrowed(cout)
    wind_e = borrowed(wind_e)
    noise = borrowed(noise)
    x = borrowed(x)
    speed_rpm = borrowed(speed_rpm)
    work = borrowed(work)
    acc = borrowed(acc)
    ref, u, u_app, w_plant, clip, wind_b, Rt, xn = borrowed(scratch)
    xm = meas.x
    tau = P.motor_tau
    for k in range(n_steps):
        t = k * dt
        # air: the gusts (earth axes) in body axes
        dcm_body_from_earth(x[0], x[1], x[2], Rt)
        for i in range(3):
            wind_b[i] = Rt[i, 0] * wind_e[k, 0] + Rt[i, 1] * wind_e[k, 1] + Rt[i, 2] * wind_e[k, 2]
            wind_b[3 + i] = Rt[i, 0] * wind_e[k, 3] + Rt[i, 1] * wind_e[k, 4] + Rt[i, 2] * wind_e[k, 5]
        # sensors: x + noise
        for j in range(12):
            xm[j] = x[j] + noise[k, j]
        # guidance, controller, allocator, motors
        reference(t, T, ref)
        smc.step(cp, cs, t, dt, meas, ref, report, cout)
        pinv.step(ap, as_, report, cout, u_max, u, clip)
        motor_lag_step(speed_rpm, u, tau, dt, u_app)
        # the metric: position error against this step's reference, after the climb
        if t >= t_after:
            ex = x[9] - ref[0]
            ey = x[10] - ref[1]
            ez = x[11] - ref[2]
            e2 = ex * ex + ey * ey + ez * ez
            acc[ACC_N] += 1.0
            acc[ACC_SQ] += e2
            acc[ACC_MAX] = max(acc[ACC_MAX], math.sqrt(e2))
        # plant
        rk4_step(x, u_app, w_plant, wind_b, P, dt, work, xn)
        for j in range(12):
            x[j] = xn[j]
    return n_steps


def new_scratch(n: int) -> tuple:
    """The per-step arrays of :func:`fly` for n rotors: the reference (11,), the commands u,
    the applied speeds squared u_app, the plant's effectiveness w_plant (ones: healthy), the clip
    counts (n,) int64, the body-axis air (6,), the DCM (3, 3) and the next state (12,)."""
    return (np.zeros(11), np.zeros(n), np.zeros(n), np.ones(n), np.zeros(n, np.int64), np.zeros(6), np.zeros((3, 3)),
            np.zeros(12))


class Reference:
    """The reference loop for a scenario (Case 1 by default: healthy, oracle, smc, joint).

    >>> ref = Reference(builtin_scenario("case1"))
    >>> ref.reset(seed=1, n_steps=65000)     # draws the wind and the noise (not part of a timing)
    >>> ref.run()                            # flies them
    >>> ref.position_rms_m

    The scenario must be healthy (no faults) with the ``smc`` controller, the ``joint``
    allocator, a level start and the plain sensors (no [imu], [fixes] or [estimator]).
    """

    def __init__(self, scenario):
        prep = prepare(scenario)
        sc = prep.scenario
        lp = prep.lp
        healthy = np.all(lp.F.w_final == 1.0)
        if not (healthy and sc.controller.kind == "smc" and sc.allocation.kind == "joint" and prep.start == "level"
                and not lp.real.on and not lp.rc.enabled):
            raise ValueError(f"scenario {sc.name!r}: the reference loop flies a healthy vehicle with kinds smc/joint "
                             "from a level start with the plain sensors")
        self.prepared = prep
        self.scenario = sc
        self.n_total = lp.n_total
        self.seed = sc.seed

    def reset(self, seed: int | None = None, n_steps: int | None = None, redraw: bool = False) -> None:
        """Back to t = 0: fresh records, and the wind and noise of ``n_steps`` steps (default: the
        whole flight) drawn from ``seed`` (default: the scenario's) as the engine seeds them.

        The draws of the last reset are kept when seed and n_steps are the same (they would be
        equal), unless ``redraw``. This matters to a timing on this project's machine: the first
        flight over newly allocated arrays (drawn, or copied) ran 0.7-1.2 us per step, a flight
        over the arrays of the flight before 0.6 us (docs/benchmarks/reference_loop.md)."""
        prep = self.prepared
        lp = prep.lp
        if seed is not None:
            self.seed = int(seed)
        n_steps = self.n_total if n_steps is None else int(n_steps)
        n = prep.vehicle.n_rotors
        if redraw or getattr(self, "_drawn", None) != (self.seed, n_steps):
            ss_noise, ss_wind, _ = np.random.SeedSequence(self.seed).spawn(3)  # engine._new_state's order
            rng_noise = np.random.Generator(np.random.PCG64(ss_noise))
            rng_wind = np.random.Generator(np.random.PCG64(ss_wind))
            dt = float(lp.dt)
            if lp.wind_on:
                _, y = simulate_dryden(prep.wind_spec, n_steps * dt, dt, rng_wind)
                self.wind_e = np.ascontiguousarray(y[:n_steps])
            else:
                self.wind_e = np.zeros((n_steps, 6))
            z = rng_noise.standard_normal((n_steps, 12))
            self.noise = np.ascontiguousarray(z * lp.noise_sigma)  # sigma = 0: exactly x (as the loop)
            self._drawn = (self.seed, n_steps)
        self.n_steps = n_steps
        self.x = prep.x0.copy()
        self.speed_rpm = np.zeros(n)  # a level start: the motors at rest (engine._speed0)
        self.work = rk4_work()
        self.cs = smc.init_state(prep.cp)
        self.as_ = pinv.init_state(prep.ap)
        self.report = new_report(n)
        P = lp.P
        self.report.mode[0] = decide_mode(P.B, self.report.w, P.Ixx, P.Iyy, lp.pair_axis, -1, self.report.axis)
        self.meas = new_measured(n)
        self.meas.u_last[:] = prep.u0
        self.cout = new_controller_output()
        self.acc = np.zeros(3)
        self.scratch = new_scratch(n)
        self.k = 0

    def run(self, n_steps: int | None = None) -> int:
        """Fly the steps drawn by :meth:`reset` (or the first ``n_steps`` of them), once per reset."""
        if self.k:
            raise RuntimeError("reset() before flying again: the reference flies its draws from t = 0 once")
        lp = self.prepared.lp
        prep = self.prepared
        n = self.n_steps if n_steps is None else min(int(n_steps), self.n_steps)
        self.k = fly(n, float(lp.dt), float(lp.t_after), float(lp.u_max), lp.P, lp.T, prep.cp, self.cs, prep.ap,
                     self.as_, self.report, self.meas, self.cout, self.wind_e, self.noise, self.x, self.speed_rpm,
                     self.work, self.acc, self.scratch)
        return self.k

    @property
    def position_rms_m(self) -> float:
        """3-D position error RMS after the climb [m] (NaN before the climb has ended)."""
        a = self.acc
        return math.sqrt(a[ACC_SQ] / a[ACC_N]) if a[ACC_N] > 0 else math.nan

    @property
    def position_max_m(self) -> float:
        return float(self.acc[ACC_MAX]) if self.acc[ACC_N] > 0 else math.nan


def main() -> None:
    import argparse
    import time

    from octoftc.scenarios.builtin import builtin_scenario

    ap = argparse.ArgumentParser(description="Fly the reference loop once and print its position error.")
    ap.add_argument("--scenario", default="case1")
    ap.add_argument("--seed", type=int, default=None)
    ap.add_argument("--duration", type=float, default=None, help="s (default: the scenario's)")
    args = ap.parse_args()
    sc = builtin_scenario(args.scenario)
    if args.duration is not None:
        sc = sc.with_(duration_s=args.duration)
    ref = Reference(sc)
    ref.reset(args.seed)
    t0 = time.perf_counter()
    ref.run()
    print(f"{sc.name} seed {ref.seed}: {ref.k} steps in {time.perf_counter() - t0:.2f} s (incl. compile); "
          f"position RMS after the climb {ref.position_rms_m:.6f} m, max {ref.position_max_m:.6f} m; "
          f"final state finite: {bool(np.all(np.isfinite(ref.x)))}")


if __name__ == "__main__":
    main()
