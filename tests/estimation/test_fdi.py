"""FDI detectors (issue 8) on short recorded flights, by replay: isolation of a single total
loss, silence in gusts, the Kalman covariance, the decision layer, determinism, bad Config."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from octoftc.errors import ConfigError
from octoftc.estimation import DETECTORS, detector_config, detector_module
from octoftc.estimation.decision import DecisionConfig, build_decision, decide, init_decision
from octoftc.estimation.replay import run_log
from octoftc.estimation.replay import TelemetryConfig, log_arrays, replay, score_replay
from octoftc.plant.dynamics import plant_params
from octoftc.plant.vehicle import load_vehicle
from octoftc.scenarios.builtin import builtin_scenario
from octoftc.sim.contracts import new_measured, new_report
from octoftc.sim.engine import simulate

ONSET = 1.5


def _flight(rotor=None, w_final=0.0, wind="paper-indoor", seed=5, duration=3.0):
    eff = [1.0] * 8
    if rotor is not None:
        eff[rotor] = w_final
    sc = builtin_scenario("case1").with_(**{
        "faults.effectiveness": eff, "faults.onset_s": ONSET, "fdi.delay_s": 1e3, "wind.preset": wind,
        "duration_s": duration, "seed": seed, "trajectory.climb_s": 1.0, "trajectory.z_des_m": -1.0})
    res = simulate(sc)
    assert res.completed, res.failure
    return res


@pytest.fixture(scope="module")
def healthy_moderate():
    return _flight(None, wind="moderate", seed=8)


@pytest.mark.parametrize("kind,rotor,telemetry", [("kalman", 2, None), ("kalman", 5, "motor"), ("smo", 6, None)])
def test_single_total_loss_isolated_to_the_right_rotor(kind, rotor, telemetry):
    res = _flight(rotor, 0.0, wind="moderate")
    tel = None if telemetry is None else TelemetryConfig(kind=telemetry, seed=1)
    rp = replay(kind, detector_config(kind), res, tel)
    s = score_replay(rp, ONSET, rms_from_s=0.5, rms_to_s=1.4)
    (ev,) = s["events"]
    assert ev["rotor"] == rotor + 1 and ev["isolated_correctly"], s
    assert ev["delay_s"] is not None and ev["delay_s"] <= 0.1, ev
    assert s["false_alarms"] == 0
    assert rp.w[-1, rotor] == 0.0 and np.all(np.delete(rp.w[-1], rotor) == 1.0)
    assert ev["rms"] < 0.05
    # nothing is reported before the onset
    assert np.all(rp.w[rp.t < ONSET] == 1.0)


def test_thrust_balance_finds_the_lost_motor_after_its_filter():
    res = _flight(3, 0.0, wind="paper-indoor", duration=4.0)
    rp = replay("thrust-balance", detector_config("thrust-balance"), res)
    (ev,) = score_replay(rp, ONSET)["events"]
    assert ev["isolated_correctly"] and 0.3 < ev["delay_s"] < 2.5, ev  # ArduPilot's 0.5-s filter: slow


def test_thrust_balance_telemetry_catches_a_motor_fault_fast():
    res = _flight(1, 0.0, wind="paper-indoor")
    rp = replay("thrust-balance", detector_config("thrust-balance"), res, TelemetryConfig(kind="motor"))
    (ev,) = score_replay(rp, ONSET)["events"]
    assert ev["isolated_correctly"] and ev["delay_s"] <= 0.2, ev


@pytest.mark.parametrize("kind", list(DETECTORS))
def test_healthy_gusty_flight_raises_nothing(kind, healthy_moderate):
    rp = replay(kind, detector_config(kind), healthy_moderate)
    assert np.all(rp.w == 1.0)
    assert rp.version[-1] == 0
    assert rp.w_hat.min() > 0.9


def test_partial_loss_estimated():
    res = _flight(4, 0.5, wind="paper-indoor", duration=3.5)
    rp = replay("kalman", detector_config("kalman"), res)
    s = score_replay(rp, ONSET, rms_from_s=1.0, rms_to_s=2.0)
    (ev,) = s["events"]
    assert ev["isolated_correctly"] and ev["delay_s"] <= 0.5
    assert ev["rms"] <= 0.05 and abs(ev["reported_final"] - 0.5) <= 0.05


def _kalman_covariances(res, p0, excite=True):
    mod = detector_module("kalman")
    t, X, U = log_arrays(res)
    if not excite:
        U = np.zeros_like(U)
    cfg = detector_config("kalman", {"p0": p0})
    p = mod.build(cfg, res.vehicle, res.scenario.dt_s, np.asarray(plant_params(res.vehicle).B))
    s = mod.init_state(p)
    N, n = U.shape
    meas, rep = new_measured(n), new_report(n)
    out = (np.zeros((N, n)), np.zeros((N, n)), np.zeros(N, np.int64), np.zeros((N, 2)))
    RPM = np.full((N, n), np.nan)
    Ps = []
    k0 = 0
    for k1 in (N // 4, N // 2, N):
        run_log(p, s, X[k0:k1], U[k0:k1], RPM[k0:k1], float(t[k0]), res.scenario.dt_s, meas, rep,
                    *(a[k0:k1] for a in out))
        Ps.append(s.P.copy())
        k0 = k1
    return Ps


def test_kalman_covariance_positive_definite_and_shrinks_under_excitation(healthy_moderate):
    p0 = 1e-3
    Ps = _kalman_covariances(healthy_moderate, p0)
    for P in Ps:
        assert np.array_equal(P, P.T)  # exactly: the update forms (Ph_a Ph_b) / s, which commutes
        assert np.linalg.eigvalsh(P).min() > 0.0
    tr = [np.trace(P) for P in Ps]
    assert tr[0] < 8 * p0 and tr[1] <= tr[0] * 1.001 and tr[2] <= tr[1] * 1.001, tr
    # no excitation (no commands, so no information): the random walk only grows it
    Pn = _kalman_covariances(healthy_moderate, p0, excite=False)
    assert np.trace(Pn[-1]) >= 8 * p0 * 0.999


def test_one_update_with_R_over_m_equals_m_updates_with_R():
    """kalman's decimated update (``update_every`` = m): with the regressor and the measurement
    held, m sequential updates with R are one update with R / m (information form: the
    information H' R^-1 H is added m times), so w_hat and P agree to rounding."""
    from octoftc.estimation.kalman import measurement_update

    rng = np.random.default_rng(3)
    n, m = 8, 4
    B = np.asarray(plant_params(load_vehicle("storm8")).B)
    Hm = B * (1e7 * (1 + 0.2 * rng.random(n)))
    A = rng.normal(size=(n, n))
    P0 = 1e-4 * (A @ A.T / n + np.eye(n))
    P0 = 0.5 * (P0 + P0.T)  # exactly symmetric, as the filter keeps it
    r_inv2 = 1.0 / np.array([0.15, 0.004, 0.004, 0.003]) ** 2
    w_true = 1.0 - 0.3 * rng.random(n)
    y = Hm @ w_true
    bias = np.zeros(4)
    Pa, wa, Ph = P0.copy(), np.ones(n), np.zeros(n)
    for _ in range(m):
        measurement_update(Pa, Hm, wa, Ph, r_inv2, y, bias, 1.0)
    Pb, wb = P0.copy(), np.ones(n)
    measurement_update(Pb, Hm, wb, Ph, r_inv2, y, bias, 1.0 / m)
    assert np.allclose(wa, wb, rtol=0, atol=1e-9), (wa, wb)
    assert np.allclose(Pa, Pb, rtol=1e-6, atol=1e-12 * np.abs(P0).max())
    assert np.array_equal(Pa, Pa.T) and np.array_equal(Pb, Pb.T)


@pytest.mark.parametrize("m", [3, 8])
def test_kalman_estimate_moves_only_on_its_update_steps(healthy_moderate, m):
    """With ``update_every`` = m and the isolation tests off (so that no update is forced),
    w_hat changes exactly on every m-th step of the detector: between them only the random-walk
    predict touches P."""
    off = {"update_every": m, "glr_threshold": 1e9, "glr_slow_threshold": 1e9, "total_glr": 1e12}
    rp = replay("kalman", detector_config("kalman", off), healthy_moderate)
    moved = np.flatnonzero(np.any(np.diff(rp.w_hat, axis=0) != 0.0, axis=1)) + 1
    assert moved.size >= (rp.w_hat.shape[0] - 2) // m - 1
    assert np.all(np.diff(moved) == m), moved[:20]


def test_kalman_runs_at_full_rate_while_isolating():
    """With ``update_every`` = 8, the estimate moves at most every 8th step before a fault, and at
    consecutive steps while the rotor is being isolated; the loss is still estimated as with
    every-step updates (to 0.05)."""
    res = _flight(4, 0.5, wind="paper-indoor", duration=3.5)
    est = {}
    for m in (1, 8):
        rp = replay("kalman", detector_config("kalman", {"update_every": m}), res)
        moved = np.flatnonzero(np.any(np.diff(rp.w_hat, axis=0) != 0.0, axis=1)) + 1
        before, after = moved[rp.t[moved] < ONSET], moved[rp.t[moved] >= ONSET]
        if m == 8:
            assert np.all(np.diff(before) % 8 == 0) and np.diff(before).min() >= 8
            assert np.diff(after).min() == 1  # full rate while isolating
        (ev,) = score_replay(rp, ONSET, rms_from_s=1.0, rms_to_s=2.0)["events"]
        assert ev["isolated_correctly"] and ev["delay_s"] <= 0.5
        est[m] = ev["reported_final"]
    assert abs(est[8] - est[1]) <= 0.05 and abs(est[8] - 0.5) <= 0.05, est


def _decide_series(w_hat, dt=0.001, **cfg):
    dc = DecisionConfig(**cfg)
    dp = build_decision(dc, dt)
    n = w_hat.shape[1]
    ds = init_decision(dp, n)
    rep = new_report(n)
    W, V = np.zeros_like(w_hat), np.zeros(w_hat.shape[0], np.int64)
    for k in range(w_hat.shape[0]):
        decide(dp, ds, w_hat[k], k * dt, rep)
        W[k] = rep.w
        V[k] = rep.version[0]
    return W, V


def test_decision_dwell_hysteresis_and_clearing():
    seg = lambda v, ms: np.tile([v, 1.0], (ms, 1))  # noqa: E731  (rotor 2 stays healthy)
    w_hat = np.vstack([seg(1.0, 50), seg(0.8, 5), seg(1.0, 50),  # a 5-ms dip: shorter than the dwell
                       seg(0.7, 200),  # a fault
                       seg(0.93, 500),  # between w_on and w_off: stays reported (hysteresis)
                       seg(0.99, 400)])  # above w_off for longer than dwell_off: cleared
    W, V = _decide_series(w_hat, w_on=0.9, w_off=0.95, dwell_on_s=0.01, dwell_off_s=0.3, quantum=0.05)
    assert np.all(W[:105, 0] == 1.0)  # the dip did not trigger
    k_on = 105 + 10 - 1
    assert W[k_on - 1, 0] == 1.0 and W[k_on, 0] == pytest.approx(0.7)
    held = W[105 + 200: 105 + 700, 0]
    assert np.all(held < 1.0)  # hysteresis holds the report ...
    assert held[-1] == pytest.approx(0.95)  # ... updated to the settled estimate (0.93 on the 0.05 grid)
    assert W[-1, 0] == 1.0 and np.all(W[:, 1] == 1.0)
    assert V[-1] == 3  # reported, updated once, cleared once


def test_decision_latches_total_loss_and_quantises_partials():
    w_hat = np.vstack([np.full((100, 1), 1.0), np.full((100, 1), 0.1), np.full((500, 1), 1.0)])
    W, V = _decide_series(w_hat, w_total=0.25, dwell_total_s=0.01)
    assert W[-1, 0] == 0.0 and V[-1] == 1  # latched: the recovery of w_hat is ignored
    W2, _ = _decide_series(w_hat, w_total=0.25, dwell_total_s=0.01, latch_total=False, dwell_off_s=0.1)
    assert W2[-1, 0] == 1.0
    # partial: reported on the quantum grid, updated only once settled and moved by > quantum
    ramp = np.concatenate([np.ones(50), np.full(300, 0.613), np.full(300, 0.52)])[:, None]
    W3, V3 = _decide_series(ramp, quantum=0.05, settle_s=0.05)
    assert W3[100, 0] == pytest.approx(0.6) and W3[-1, 0] == pytest.approx(0.5)
    assert V3[-1] == 2


def test_decision_asserted_total_is_immediate_latched_and_cleared():
    dp = build_decision(DecisionConfig(w_total=0.25, dwell_total_s=0.01), 0.001)
    ds = init_decision(dp, 3)
    rep = new_report(3)
    decide(dp, ds, np.ones(3), 0.0, rep)
    assert np.all(rep.w == 1.0) and rep.version[0] == 0
    ds.total_now[1] = 1  # the detector's own confirmed total-loss test, w_hat still 1
    assert decide(dp, ds, np.ones(3), 0.001, rep)
    assert list(rep.w) == [1.0, 0.0, 1.0] and rep.version[0] == 1 and ds.total_now[1] == 0
    for k in range(600):  # latched: w_hat back at 1 for longer than any dwell changes nothing
        decide(dp, ds, np.ones(3), 0.002 + k * 0.001, rep)
    assert list(rep.w) == [1.0, 0.0, 1.0] and rep.version[0] == 1


def _loop_flight(events, wind="moderate", seed=5, duration=3.0, kind="kalman", **fdi):
    sc = builtin_scenario("case1").with_(**{
        "fdi": {"kind": kind, **fdi}, "faults": {"events": events}, "wind.preset": wind, "log_every": 0,
        "duration_s": duration, "seed": seed, "trajectory.climb_s": 1.0, "trajectory.z_des_m": -1.0})
    return simulate(sc)


@pytest.mark.parametrize("kind", ["kalman", "smo"])
@pytest.mark.parametrize("rotor", [1, 6])
def test_fast_total_loss_test_in_the_loop(kind, rotor):
    """A total loss is reported within 2 steps of the first data it touches (the fast test on
    the unfiltered residual, residual.total_loss_test, shared by kalman and smo), to the right
    rotor; disabling the test leaves the filtered path (more than 10 ms)."""
    ev = [{"rotor": rotor, "onset_s": ONSET, "effectiveness": 0.0}]
    r = _loop_flight(ev, kind=kind)
    (e,) = r.metrics["fdi"]["events"]
    assert r.completed and e["isolated_correctly"] and e["delay_s"] <= 0.0025, e
    assert r.metrics["fdi_false_alarms"] == 0 and r.report["w"][rotor - 1] == 0.0
    (e0,) = _loop_flight(ev, kind=kind, total_glr=0.0).metrics["fdi"]["events"]
    assert e0["isolated_correctly"] and e0["delay_s"] > 0.01, e0


@pytest.mark.parametrize("kind", ["kalman"])
def test_fast_test_leaves_partial_losses_to_the_filter(kind):
    """A loss to 0.5 is not a total loss for the fast test (the one-step fit stays above
    w_total): it is reported partial, near 0.5, never 0. (Not smo: its adaptive law takes this
    flight's loss to 0 with or without the fast test, the known "reported at the wrong level"
    case of docs/fdi.md.)"""
    r = _loop_flight([{"rotor": 3, "onset_s": ONSET, "effectiveness": 0.5}], wind="paper-indoor", duration=3.5,
                     kind=kind)
    (e,) = r.metrics["fdi"]["events"]
    assert e["isolated_correctly"] and e["delay_s"] <= 0.5
    assert abs(r.report["w"][2] - 0.5) <= 0.06, r.report


def test_replay_is_deterministic():
    res = _flight(1, 0.5, wind="moderate", seed=9)
    a = replay("kalman", detector_config("kalman"), res, TelemetryConfig(kind="motor", seed=3))
    b = replay("kalman", detector_config("kalman"), res, TelemetryConfig(kind="motor", seed=3))
    assert np.array_equal(a.w_hat, b.w_hat) and np.array_equal(a.w, b.w) and np.array_equal(a.version, b.version)


@pytest.mark.parametrize("kind,data,field", [
    ("kalman", {"tau_s": -0.01}, "fdi.tau_s"),
    ("kalman", {"q_w": float("nan")}, "fdi.q_w"),
    ("kalman", {"sigma_Fz": 1.0}, "fdi.sigma_Fz"),
    ("smo", {"rho_LM_Nm": 0.0}, "fdi.rho_LM_Nm"),
    ("thrust-balance", {"balance_on": 0.5}, "fdi.balance_on"),
    ("kalman", {"decision": {"w_on": 1.5}}, "fdi.decision.w_on"),
    ("kalman", {"update_every": 0}, "fdi.update_every"),
    ("kalman", {"update_every": 2.5}, "fdi.update_every"),
    ("kalman", {"update_every": 21}, "fdi.update_every"),
])
def test_bad_config_fields_are_rejected_by_name(kind, data, field):
    with pytest.raises(ConfigError) as ei:
        detector_config(kind, data)
    assert ei.value.field == field
    assert field.removeprefix("fdi.") in str(ei.value)


def test_decision_order_and_unknown_kind_rejected():
    with pytest.raises(ConfigError) as ei:
        detector_config("kalman", {"decision": {"w_on": 0.95, "w_off": 0.9}})
    assert "w_off" in str(ei.value)
    with pytest.raises(ConfigError) as ei:
        detector_config("luenberger")
    assert ei.value.field == "fdi.kind"


def test_uncompiled_path_agrees(tmp_path):
    """The same kernels run with NUMBA_DISABLE_JIT=1 and give the same report (0.4 s of log)."""
    res = _flight(2, 0.0, wind="paper-indoor", seed=4, duration=1.7)
    t, X, U = log_arrays(res)
    k0 = int(1.3 / res.scenario.dt_s)
    np.savez(tmp_path / "log.npz", X=X[k0:], U=U[k0:], t0=t[k0])
    code = r"""
import json, sys, numpy as np
from octoftc.estimation import detector_config, detector_module
from octoftc.plant.vehicle import load_vehicle
from octoftc.plant.dynamics import plant_params
from octoftc.sim.contracts import new_measured, new_report
from octoftc.estimation.replay import run_log
d = np.load(sys.argv[1]); X, U = d["X"], d["U"]; N = X.shape[0]
veh = load_vehicle("storm8"); mod = detector_module("kalman")
p = mod.build(detector_config("kalman"), veh, 0.001, np.asarray(plant_params(veh).B)); s = mod.init_state(p)
out = (np.zeros((N, 8)), np.zeros((N, 8)), np.zeros(N, np.int64), np.zeros((N, 2)))
run_log(p, s, X, U, np.full((N, 8), np.nan), float(d["t0"]), 0.001, new_measured(8), new_report(8), *out)
print(json.dumps({"w_hat": out[0][-1].tolist(), "w": out[1][-1].tolist(), "v": int(out[2][-1])}))
"""
    outs = []
    for jit_off in ("1", "0"):
        env = dict(os.environ, NUMBA_DISABLE_JIT=jit_off)
        r = subprocess.run([sys.executable, "-c", code, str(tmp_path / "log.npz")], capture_output=True, text=True,
                           env=env, timeout=120)
        assert r.returncode == 0, r.stderr
        outs.append(json.loads(r.stdout.strip().splitlines()[-1]))
    assert outs[0]["w"] == outs[1]["w"] and outs[0]["v"] == outs[1]["v"]
    assert outs[0]["w"][2] == 0.0
    np.testing.assert_allclose(outs[0]["w_hat"], outs[1]["w_hat"], atol=1e-9)

