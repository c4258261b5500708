"""The closed loop: every case stays bounded, the reproduction's acceptance numbers hold
on the full manoeuvre (a 65 s case takes about 0.07 s compiled), determinism, divergence
reporting, and the uncompiled path agreeing with the compiled one."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from octoftc.scenarios.builtin import RELAXED, builtin_names, builtin_scenario
from octoftc.allocation.modes import MODE_NO_YAW
from octoftc.sim.engine import simulate

CASES = ["case1", "case2", "case3", "case4", "case5"]


@pytest.fixture(scope="module")
def full_runs():
    return {c: simulate(builtin_scenario(c).with_(log_every=0)).metrics for c in CASES}


@pytest.mark.parametrize("name", [n for n in builtin_names()
                                  if n not in ("case1-literal", "case3-printed", "case4-clip")])
def test_short_run_of_every_case_stays_bounded(name):
    res = simulate(builtin_scenario(name).with_(duration_s=4.0))
    assert res.completed, res.failure
    tilt = np.degrees(np.arccos(np.cos(res.channel("phi")) * np.cos(res.channel("theta"))))
    # the paper option of Case 4 (blocks, printed weighting) tilts up to about 20 deg while it spins up, and
    # quad-x with one rotor lost spins up from level under the primary-axis controller through a transient
    # tilt of 28.6 deg at 2.2 s (docs/spinning.md, section 5); the RELAXED built-ins start and stay at their
    # relaxed hover's tilt (17 to 45 deg), so theirs is measured from the start
    base = tilt[0] if name in RELAXED else 0.0
    assert tilt.max() - base < (35.0 if name == "quadx-1lost" else 30.0 if name.endswith("-paper") else 15.0)
    assert np.all(np.isfinite(res.log))


def test_acceptance_position_tracking(full_runs):
    limits = {"case1": 0.05, "case2": 0.05, "case3": 0.05, "case4": 0.10, "case5": 0.15}
    for c, lim in limits.items():
        m = full_runs[c]
        assert m["completed"], (c, m["failure"])
        assert m["position_rms_error_m"] <= lim, (c, m["position_rms_error_m"])
    assert full_runs["case5"]["tilt_rms_deg"] <= 3.0  # no wobble


def test_acceptance_case1(full_runs):
    m = full_runs["case1"]
    assert m["outer_s_max"] <= 0.1
    assert m["inner_s_max"] <= 0.03
    assert np.allclose(m["rotor_speed_mean_rpm"], 4368.0, rtol=0.02)
    quiet = simulate(builtin_scenario("case1").with_(log_every=0, **{"noise.enabled": False})).metrics
    assert quiet["inner_s_max"] <= 1e-3


def test_acceptance_rotor_patterns(full_runs):
    m3 = np.array(full_runs["case3"]["rotor_speed_mean_rpm"])
    np.testing.assert_allclose(m3[[0, 7]], 4728.0, rtol=0.10)  # E3 trim: rotors 1, 8 low
    np.testing.assert_allclose(m3[[2, 5]], 7346.0, rtol=0.10)  # rotors 3, 6 high
    m4 = np.array(full_runs["case4"]["rotor_speed_mean_rpm"])
    assert m4[6] < m4[3] / 3 and m4[6] < m4[7] / 3  # rotor 7 is the slow rotor
    for c in ("case4", "case5"):
        assert 800 <= abs(full_runs[c]["yaw_rate_mean_dps"]) <= 1400, c
    assert full_runs["case4"]["mode"] == "no-yaw" and full_runs["case5"]["mode"] == "roll-only"


def test_failed_rotors_get_no_command(full_runs):
    for c in CASES:
        sc = builtin_scenario(c)
        mean = np.array(full_runs[c]["rotor_speed_mean_rpm"])
        assert np.all(mean[np.asarray(sc.faults.effectiveness) == 0] == 0.0), c


def test_determinism_and_seed_dependence():
    sc = builtin_scenario("case2").with_(duration_s=3.0)
    a, b = simulate(sc), simulate(sc)
    assert np.array_equal(a.log, b.log)
    assert np.array_equal(a.raw_metrics, b.raw_metrics)
    c = simulate(sc.with_(seed=2))
    assert not np.array_equal(a.log, c.log)


def test_wind_and_noise_switches_isolate_their_sources():
    sc = builtin_scenario("case1").with_(duration_s=2.0)
    a = simulate(sc.with_(**{"wind.enabled": False}))
    assert np.all(a.channel("wind_u") == 0.0)
    b = simulate(sc.with_(**{"noise.enabled": False}))
    assert np.array_equal(b.channel("phi"), b.channel("phi_meas"))
    # switching the wind off leaves the noise sequence unchanged (separate generators)
    noise_a = a.channel("phi_meas") - a.channel("phi")
    noise_c = simulate(sc).channel("phi_meas") - simulate(sc).channel("phi")
    np.testing.assert_allclose(noise_a, noise_c, rtol=0, atol=1e-15)  # equal up to the rounding of x + n - x


def test_hover_without_disturbances_is_an_equilibrium():
    sc = builtin_scenario("case1").with_(duration_s=3.0, **{"wind.enabled": False, "noise.enabled": False,
                                                             "trajectory.amplitude_m": 0.0, "trajectory.z_des_m": 0.0})
    res = simulate(sc)
    assert np.max(np.abs(res.log[:, 1:13])) < 1e-9
    np.testing.assert_allclose(res.channel("rotor1_speed"), 4368.025, rtol=1e-6)


def test_unallocated_wrench_is_zero_when_the_allocation_is_exact():
    res = simulate(builtin_scenario("case2").with_(duration_s=3.0))
    for ch in ("Fz_unallocated", "L_unallocated", "M_unallocated", "N_unallocated"):
        assert np.max(np.abs(res.channel(ch))) < 1e-9, ch


def test_divergence_is_reported_not_returned_as_nan():
    res = simulate(builtin_scenario("case3-printed"))
    assert not res.completed
    assert res.failure["time_s"] < 1.0 and "tilt" in res.failure["reason"]
    assert np.all(np.isfinite(res.log))
    m = res.metrics
    assert m["completed"] is False and m["failure"]["reason"]


def test_fault_in_flight_and_delayed_fdi():
    sc = builtin_scenario("case3").with_(duration_s=20.0, **{"faults.onset_s": 12.0, "fdi.delay_s": 0.05})
    res = simulate(sc)
    assert res.completed, res.failure
    assert res.metrics["mode"] == "full" and res.metrics["mode_full_s"] == pytest.approx(20.0)
    assert np.all(res.channel("fdi_version")[res.channel("t") < 12.05] == 0)  # the report changed once, 50 ms late
    assert np.all(res.channel("fdi_version")[res.channel("t") >= 12.05] == 1)
    t = res.channel("t")
    r2 = res.channel("rotor2_speed")
    assert r2[t < 12.0].min() > 3000 and np.all(r2[t > 12.1] == 0.0)
    assert res.metrics["position_max_error_m"] < 0.5


def test_uncompiled_path_matches_compiled():
    code = ("import json, numpy as np;"
            "from octoftc.scenarios.builtin import builtin_scenario;"
            "from octoftc.sim.engine import simulate;"
            "r = simulate(builtin_scenario('case5').with_(duration_s=0.3));"
            "print(json.dumps(r.log.tolist()))")
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    py = np.array(json.loads(out.stdout))
    jit = simulate(builtin_scenario("case5").with_(duration_s=0.3)).log
    np.testing.assert_allclose(py, jit, rtol=1e-9, atol=1e-12)


def test_demonstrations_fail_the_way_the_report_says():
    clip = simulate(builtin_scenario("case4-clip").with_(log_every=0))
    assert not clip.completed and clip.failure["time_s"] < 5.0  # plain clipping at 0 rpm cannot fly Case 4
    lit = simulate(builtin_scenario("case1-literal").with_(log_every=0))
    assert not lit.completed and lit.failure["time_s"] > 10.0  # E7 literal: drifts off and leaves the bound
    wob = simulate(builtin_scenario("case5-paper-jr0").with_(log_every=0)).metrics
    ok = simulate(builtin_scenario("case5-jr0").with_(log_every=0)).metrics
    assert wob["completed"] and wob["tilt_rms_deg"] > 5.0  # the D9 wobble of the printed roll law
    assert ok["completed"] and ok["tilt_rms_deg"] < 1.0 and ok["position_rms_error_m"] < 0.05


def test_paper_option_shows_the_printed_structure(full_runs):
    """E6b: the printed blocks of (96) sag in altitude; E7: the position-only form lags the rose."""
    p1 = simulate(builtin_scenario("case1-paper").with_(log_every=0)).metrics
    p3 = simulate(builtin_scenario("case3-paper").with_(log_every=0)).metrics
    assert p1["completed"] and 0.1 < p1["position_rms_error_m"] < 0.3  # notes E7: about 0.2 m
    assert p3["completed"] and p3["altitude_rms_error_m"] > 0.3 > 10 * full_runs["case3"]["altitude_rms_error_m"]


def test_trim_aware_mode_gives_up_yaw_when_only_a_yaw_free_hover_exists():
    # {1, 2, 3, 5}: full rank, but spins (+, -, +, +) cannot zero the yaw moment at a level hover
    w = [1, 1, 1, 0, 1, 0, 0, 0]
    sc = builtin_scenario("case1").with_(duration_s=2.0, **{"faults.effectiveness": w})
    assert simulate(sc).metrics["mode"] == "full"
    trim = simulate(sc.with_(**{"modes.select": "trim"}))
    assert trim.metrics["mode"] == "no-yaw" and trim.metrics["mode_full_s"] == 0.0
    # a full-rank set with no level hover at all (class relaxed: {1, 2, 3, 4}) gives up yaw too
    from octoftc.plant.geometry import effectiveness_matrix
    from octoftc.plant.vehicle import load_vehicle
    from octoftc.sim.engine import trim_aware_mode

    veh = load_vehicle("storm8")
    B = effectiveness_matrix(veh)
    wr = np.array([1.0, 1, 1, 1, 0, 0, 0, 0])
    assert np.linalg.matrix_rank(B * wr) == 4 and trim_aware_mode(B, wr, veh.weight_N, np.inf) == MODE_NO_YAW
    # a set whose full hover exists keeps yaw
    assert simulate(builtin_scenario("case3").with_(duration_s=1.0, **{"modes.select": "trim"})).metrics[
        "mode"] == "full"
