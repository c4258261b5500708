"""Properties of the Dryden turbulence model (octoftc.environment.dryden) and `octoftc wind`.

Statistical tolerances are derived from the model itself (standard error of the sample
variance from the autocovariance; Welch degrees of freedom), and every record has a fixed
seed, so the tests are deterministic.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import linalg, signal

from octoftc._numba import JIT_DISABLED
from octoftc.errors import ConfigError
from octoftc.environment import dryden as dr
from octoftc.environment.dryden import (
    SPECS, WIND_PRESETS, DrydenSpec, discretize, dryden_initial_state, dryden_preset, dryden_psd, dryden_step,
    dryden_variance, simulate_dryden, state_space, stationary_covariance,
)

CHANNELS = ("u", "v", "w", "p", "q", "r")
SPEC_KEYS = ["spec", "sigma_u_mps", "sigma_v_mps", "sigma_w_mps", "length_u_m", "length_v_m", "length_w_m",
             "airspeed_mps", "span_m"]
CSV_COLUMNS = "t_s,u_mps,v_mps,w_mps,p_radps,q_radps,r_radps"

# Short time constants (L/V <= 0.8 s) so that 1e6 samples hold >1000 correlation times;
# sigma_v != sigma_w and L_v != L_w so that a swapped q/r drive changes the variances.
STAT_SPECS = {
    "MIL-F-8785C": DrydenSpec("MIL-F-8785C", 1.0, 0.8, 0.6, 25.0, 25.0, 12.5, 50.0, 2.0),
    "MIL-HDBK-1797": DrydenSpec("MIL-HDBK-1797", 1.0, 0.8, 0.6, 25.0, 20.0, 8.0, 50.0, 2.0),
}
STEPS = {1e-3: 1000.0, 5e-3: 5000.0}  # dt -> record length [s] (1e6 samples each)


@pytest.fixture(scope="module")
def records():
    """One long record per (spec, dt), fixed seeds."""
    out = {}
    for i, (name, sp) in enumerate(STAT_SPECS.items()):
        for j, (dt, T) in enumerate(STEPS.items()):
            t, y = simulate_dryden(sp, T, dt, np.random.default_rng(1000 + 10 * i + j))
            out[name, dt] = (sp, t, y)
    return out


def _variance_standard_error(D, n):
    """SE of the sample variance of each channel for n samples of a stationary Gaussian
    process: sqrt(2 sum_k gamma_k^2 / n), gamma_k = diag(C Ad^k P C^T)."""
    P = stationary_covariance(D)
    C = np.asarray(D.C)
    M = P.copy()
    g0 = np.einsum("ij,jk,ik->i", C, M, C)
    acc = g0 ** 2
    for _ in range(1, 10 ** 6):
        M = D.Ad @ M
        g = np.einsum("ij,jk,ik->i", C, M, C)
        acc += 2.0 * g ** 2
        if np.all(np.abs(g) <= 1e-7 * g0):
            break
    return np.sqrt(2.0 * acc / n)


# ------------------------------------------------------------------------------------
# Variance and spectrum
# ------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", list(STAT_SPECS))
def test_realisation_matches_spec_formulas_exactly(name):
    """The state-space realisation reproduces the spec spectra and variances (no sampling)."""
    sp = STAT_SPECS[name]
    A, B, C = state_space(sp)
    w = np.logspace(-3, 3, 61)
    G = np.array([C @ np.linalg.solve(1j * wk * np.eye(8) - A, B) for wk in w])  # (n, 6, 4)
    psd_ss = np.einsum("kij,kij->ik", G, G.conj()).real / math.pi
    np.testing.assert_allclose(psd_ss, dryden_psd(sp, w), rtol=1e-10, atol=0)
    P = linalg.solve_continuous_lyapunov(A, -B @ B.T)
    np.testing.assert_allclose(np.diag(C @ P @ C.T), dryden_variance(sp), rtol=1e-8)
    for dt in STEPS:
        D = discretize(sp, dt)
        np.testing.assert_allclose(np.diag(D.C @ stationary_covariance(D) @ D.C.T), dryden_variance(sp), rtol=1e-8)


def test_variance_u_v_w_is_requested_sigma_squared():
    """PSD convention: integral_0^inf |H|^2 d omega = sigma^2 (not sigma^2/pi, not 3 %)."""
    for sp in STAT_SPECS.values():
        var = dryden_variance(sp)
        np.testing.assert_allclose(var[:3], [sp.sigma_u_mps ** 2, sp.sigma_v_mps ** 2, sp.sigma_w_mps ** 2])
        # independent numerical integral of the spec spectrum
        w = np.logspace(-6, 6, 400001)
        integ = np.trapezoid(dryden_psd(sp, w), w, axis=1)
        np.testing.assert_allclose(integ, var, rtol=2e-3)


@pytest.mark.parametrize("dt", list(STEPS))
@pytest.mark.parametrize("name", list(STAT_SPECS))
def test_sample_variance_every_channel(records, name, dt):
    sp, t, y = records[name, dt]
    var = dryden_variance(sp)
    se = _variance_standard_error(discretize(sp, dt), len(t))
    z = (y.var(axis=0) - var) / se
    assert np.all(se / var < 0.035), "record too short for a meaningful test"
    for ch, zi, r in zip(CHANNELS, z, y.var(axis=0) / var):
        assert abs(zi) < 4.5, f"{name} dt={dt}: var({ch}) ratio {r:.4f} is {zi:.1f} standard errors off"


@pytest.mark.parametrize("dt", list(STEPS))
@pytest.mark.parametrize("name", list(STAT_SPECS))
def test_welch_psd_matches_spec_spectrum(records, name, dt):
    """Band-averaged Welch PSD vs. 2 pi Phi(2 pi f) (plus its aliases, the only dt effect)."""
    sp, t, y = records[name, dt]
    fs = 1.0 / dt
    nper = 2 ** int(round(math.log2(fs * 20.0)))  # df ~ 0.05 Hz
    f, pxx = signal.welch(y, fs=fs, nperseg=nper, axis=0)
    n_seg = 2 * len(t) // nper - 1
    k = np.arange(-400, 401)
    ana = sum(2 * math.pi * dryden_psd(sp, 2 * math.pi * np.abs(f + kk * fs)) for kk in k)
    edges = np.logspace(math.log10(0.1), math.log10(0.4 * fs), 11)
    for lo, hi in zip(edges[:-1], edges[1:]):
        m = (f >= lo) & (f < hi)
        nb = int(m.sum())
        se = 1.0 / math.sqrt(max(1.0, nb / 2.0) * n_seg * 0.9)
        ratio = pxx[m].mean(axis=0) / ana[:, m].mean(axis=1)
        for ch, r in zip(CHANNELS, ratio):
            assert abs(r - 1.0) < 4.0 * se + 0.03, f"{name} dt={dt} {ch} band {lo:.3g}-{hi:.3g} Hz: ratio {r:.3f}"


def test_spectrum_independent_of_dt_below_nyquist(records):
    """Same spec, two steps: the low-frequency PSD agrees (exact discretisation)."""
    for name in STAT_SPECS:
        ests = []
        for dt in STEPS:
            sp, t, y = records[name, dt]
            f, pxx = signal.welch(y, fs=1 / dt, nperseg=2 ** int(round(math.log2(20.0 / dt))), axis=0)
            m = (f > 0.2) & (f < 20.0)
            ests.append(pxx[m].mean(axis=0))
        np.testing.assert_allclose(ests[0], ests[1], rtol=0.08)


# ------------------------------------------------------------------------------------
# Which noise drives which rate
# ------------------------------------------------------------------------------------

def test_q_driven_by_w_noise_and_r_by_v_noise_structurally():
    D = discretize(STAT_SPECS["MIL-F-8785C"], 1e-3)
    C, Ld, Ad = np.asarray(D.C), np.asarray(D.Ld), np.asarray(D.Ad)
    w_states, v_states = [4, 5, 6], [1, 2, 3]
    assert set(np.flatnonzero(C[4])) <= set(w_states)  # q reads only the w block
    assert set(np.flatnonzero(C[5])) <= set(v_states)  # r reads only the v block
    assert set(np.flatnonzero(C[2])) <= set(w_states) and set(np.flatnonzero(C[1])) <= set(v_states)
    # the w block is driven only by its own noise columns, and does not couple to others
    others = [i for i in range(8) if i not in w_states]
    assert not np.any(Ld[np.ix_(w_states, others)]) and not np.any(Ad[np.ix_(w_states, others)])
    others = [i for i in range(8) if i not in v_states]
    assert not np.any(Ld[np.ix_(v_states, others)]) and not np.any(Ad[np.ix_(v_states, others)])
    assert np.allclose(Ad, np.tril(Ad)) and not np.any(np.triu(Ad, 1))


@pytest.mark.parametrize("name", list(STAT_SPECS))
def test_q_follows_w_and_r_follows_v_as_the_spec_filters(records, name):
    """Cross-spectral estimate of q/w and r/v equals S (j w / V) / (1 + j w T); q is
    incoherent with v and r with w."""
    sp, t, y = records[name, 5e-3]
    fs = 200.0
    V, b = sp.airspeed_mps, sp.span_m
    for rate, lin, other, T, sgn in ((4, 2, 1, 4 * b / (math.pi * V), dr.S_Q),
                                     (5, 1, 2, 3 * b / (math.pi * V), dr.S_R)):
        f, pxy = signal.csd(y[:, lin], y[:, rate], fs=fs, nperseg=4096)
        _, pxx = signal.welch(y[:, lin], fs=fs, nperseg=4096)
        m = (f > 0.2) & (f < 10.0)
        h_est = pxy[m] / pxx[m]
        jw = 2j * math.pi * f[m]
        h_ana = sgn * (jw / V) / (1 + jw * T)
        np.testing.assert_allclose(np.abs(h_est), np.abs(h_ana), rtol=0.03)
        assert np.max(np.abs(np.angle(h_est / h_ana))) < 0.03
        _, coh_lin = signal.coherence(y[:, lin], y[:, rate], fs=fs, nperseg=4096)
        _, coh_other = signal.coherence(y[:, other], y[:, rate], fs=fs, nperseg=4096)
        assert np.median(coh_lin[m]) > 0.99
        assert np.median(coh_other[m]) < 0.01
    # sign convention q_g = -dw/dx, r_g = +dv/dx: q_k against the past increment of w over
    # about one filter time constant (and r against v); no correlation across the pairs
    M = max(1, round(4 * b / (math.pi * V) * fs))
    dw, dv = y[M:, 2] - y[:-M, 2], y[M:, 1] - y[:-M, 1]
    assert np.corrcoef(y[M:, 4], dw)[0, 1] < -0.7
    assert np.corrcoef(y[M:, 5], dv)[0, 1] > 0.7
    assert abs(np.corrcoef(y[M:, 4], dv)[0, 1]) < 0.02 and abs(np.corrcoef(y[M:, 5], dw)[0, 1]) < 0.02


# ------------------------------------------------------------------------------------
# Determinism, engine path, JIT
# ------------------------------------------------------------------------------------

def test_same_seed_bit_identical_different_seed_differs():
    sp = dryden_preset("paper-indoor")
    _, a = simulate_dryden(sp, 5.0, 1e-3, np.random.default_rng(42))
    _, b = simulate_dryden(sp, 5.0, 1e-3, np.random.default_rng(42))
    _, c = simulate_dryden(sp, 5.0, 1e-3, np.random.default_rng(43))
    assert np.array_equal(a, b)
    assert not np.any(np.all(a == c, axis=0))


def test_step_loop_equals_simulate_and_is_stationary_from_t0():
    """The engine's path (initial state + dryden_step) is simulate_dryden bit for bit."""
    sp = STAT_SPECS["MIL-HDBK-1797"]
    t, y = simulate_dryden(sp, 0.5, 1e-3, np.random.default_rng(5))
    rng = np.random.default_rng(5)
    D = discretize(sp, 1e-3)
    x = dryden_initial_state(D, rng)
    buf = np.zeros(D.Ld.shape[1])
    assert buf.shape == (dr.N_NOISE,) and x.shape == (dr.N_STATES,)
    out = np.zeros(6)
    ym = np.empty_like(y)
    for k in range(len(t)):
        dryden_step(x, D, rng, buf, out)
        ym[k] = out
    assert np.array_equal(ym, y)
    # stationary start: the variance of y at t = 0 over many draws is sigma^2
    rng = np.random.default_rng(9)
    y0 = np.array([D.C @ dryden_initial_state(D, rng) for _ in range(4000)])
    np.testing.assert_allclose(y0.var(axis=0) / dryden_variance(sp), 1.0, atol=5 * math.sqrt(2 / 4000))


_NOJIT_SCRIPT = """
import sys, numpy as np
from octoftc._numba import JIT_DISABLED
from octoftc.environment.dryden import DrydenSpec, simulate_dryden
assert JIT_DISABLED
sp = DrydenSpec("MIL-F-8785C", 1.0, 0.8, 0.6, 25.0, 25.0, 12.5, 50.0, 2.0)
t, y = simulate_dryden(sp, 0.3, 1e-3, np.random.default_rng(77))
np.save(sys.argv[1], y)
"""


def test_jit_disabled_path_equals_jit(tmp_path):
    path = tmp_path / "nojit.npy"
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    subprocess.run([sys.executable, "-c", _NOJIT_SCRIPT, str(path)], check=True, env=env, timeout=120)
    y_py = np.load(path)
    sp = STAT_SPECS["MIL-F-8785C"]
    _, y = simulate_dryden(sp, 0.3, 1e-3, np.random.default_rng(77))
    if JIT_DISABLED:
        pytest.skip("this test process itself runs without JIT")
    np.testing.assert_allclose(y, y_py, rtol=0, atol=1e-12 * np.abs(y).max())


def test_none_preset_is_exactly_zero():
    _, y = simulate_dryden(dryden_preset("none"), 1.0, 1e-3, np.random.default_rng(0))
    assert not np.any(y)


# ------------------------------------------------------------------------------------
# Presets
# ------------------------------------------------------------------------------------

def test_paper_indoor_resolved_numbers():
    sp = dryden_preset("paper-indoor")
    assert sp.to_dict() == dict(spec="MIL-F-8785C", sigma_u_mps=0.13, sigma_v_mps=0.13, sigma_w_mps=0.13,
                                length_u_m=10.0, length_v_m=10.0, length_w_m=5.0, airspeed_mps=1.0,
                                span_m=dr.PAPER_INDOOR_SPAN_M)
    rates = np.degrees(np.sqrt(dryden_variance(sp)[3:]))
    assert abs(math.sqrt(np.mean(rates ** 2)) - 1.3) < 0.05  # RMS rate intensity ~ 1.3 deg/s
    # 1797 form of the same turbulence has the same spectra
    sp97 = dryden_preset("paper-indoor", spec="MIL-HDBK-1797")
    w = np.logspace(-3, 2, 50)
    np.testing.assert_allclose(dryden_psd(sp97, w), dryden_psd(sp, w), rtol=1e-12)


def test_paper_indoor_peaks_over_65_s():
    """Fig. 3: gusts up to ~0.4 m/s, rates up to ~4 deg/s over a 65 s record at 1 ms."""
    sp = dryden_preset("paper-indoor")
    gust, rate = [], []
    for seed in range(10):
        _, y = simulate_dryden(sp, 65.0, 1e-3, np.random.default_rng(seed))
        gust.append(np.abs(y[:, :3]).max())
        rate.append(math.degrees(np.abs(y[:, 3:]).max()))
    assert 0.33 <= np.median(gust) <= 0.47, gust
    assert 3.5 <= np.median(rate) <= 5.0, rate
    assert 0.2 <= min(gust) and max(gust) <= 0.7
    assert 2.5 <= min(rate) and max(rate) <= 7.5


@pytest.mark.parametrize("spec", SPECS)
def test_spec_presets_follow_low_altitude_formulas(spec):
    h_m = 30.48  # 100 ft
    k = 0.177 + 0.000823 * 100.0
    for name, w20_kt in (("light", 15.0), ("moderate", 30.0), ("severe", 45.0)):
        sp = dryden_preset(name, altitude_m=h_m, spec=spec)
        sw = 0.1 * w20_kt * 1852.0 / 3600.0
        lu = 100.0 / k ** 1.2 * 0.3048
        assert sp.spec == spec
        assert sp.sigma_w_mps == pytest.approx(sw, rel=1e-12)
        assert sp.sigma_u_mps == pytest.approx(sw / k ** 0.4, rel=1e-12) == sp.sigma_v_mps
        assert sp.length_u_m == pytest.approx(lu, rel=1e-12)
        if spec == "MIL-F-8785C":
            assert sp.length_v_m == pytest.approx(lu) and sp.length_w_m == pytest.approx(h_m)
        else:
            assert sp.length_v_m == pytest.approx(lu / 2) and sp.length_w_m == pytest.approx(h_m / 2)
        # airspeed: mean wind of the log profile at h (>= the floor)
        z0 = 0.15 * 0.3048
        vw = w20_kt * 1852 / 3600 * math.log(h_m / z0) / math.log(20 * 0.3048 / z0)
        assert sp.airspeed_mps == pytest.approx(max(dr.AIRSPEED_FLOOR_MPS, vw))
        assert sp.span_m == dr.DEFAULT_SPAN_M


def test_both_specs_describe_the_same_low_altitude_turbulence():
    w = np.logspace(-3, 3, 80)
    for name in ("light", "moderate", "severe"):
        a = dryden_preset(name, altitude_m=20.0, spec="MIL-F-8785C")
        b = dryden_preset(name, altitude_m=20.0, spec="MIL-HDBK-1797")
        np.testing.assert_allclose(dryden_psd(b, w), dryden_psd(a, w), rtol=1e-12)


def test_variance_does_not_depend_on_airspeed():
    sp = dryden_preset("light")
    fast = DrydenSpec(**{**sp.to_dict(), "airspeed_mps": 10 * sp.airspeed_mps})
    np.testing.assert_allclose(dryden_variance(fast), dryden_variance(sp), rtol=1e-8)


def test_default_altitude_and_overrides():
    sp = dryden_preset("moderate")
    assert sp.length_w_m == pytest.approx(dr.DEFAULT_ALTITUDE_M)
    sp = dryden_preset("light", airspeed_mps=3.0, span_m=1.5)
    assert (sp.airspeed_mps, sp.span_m) == (3.0, 1.5)
    assert dryden_preset("paper-indoor", altitude_m=10.0) == dryden_preset("paper-indoor")
    assert set(WIND_PRESETS) >= {"paper-indoor", "light", "moderate", "severe"}


def test_to_dict_keys_and_round_trip():
    sp = dryden_preset("severe", altitude_m=50.0)
    d = sp.to_dict()
    assert list(d) == SPEC_KEYS
    assert DrydenSpec.from_dict(json.loads(json.dumps(d))) == sp


# ------------------------------------------------------------------------------------
# Validation: every error names its field
# ------------------------------------------------------------------------------------

_GOOD = dict(spec="MIL-F-8785C", sigma_u_mps=1.0, sigma_v_mps=1.0, sigma_w_mps=1.0, length_u_m=10.0,
             length_v_m=10.0, length_w_m=5.0, airspeed_mps=1.0, span_m=1.0)


@pytest.mark.parametrize("field,value", [
    ("sigma_u_mps", -0.1), ("sigma_v_mps", -1.0), ("sigma_w_mps", float("nan")),
    ("length_u_m", -5.0), ("length_v_m", 0.0), ("length_w_m", float("inf")),
    ("airspeed_mps", -1.0), ("airspeed_mps", 0.0), ("span_m", -2.0), ("span_m", 0.0),
    ("spec", "MIL-STD-XYZ"), ("sigma_u_mps", "big"), ("span_m", True),
])
def test_spec_validation_names_field(field, value):
    with pytest.raises(ConfigError) as ei:
        DrydenSpec(**{**_GOOD, field: value})
    assert ei.value.field == field and f"'{field}'" in str(ei.value)
    assert isinstance(ei.value, ValueError)


@pytest.mark.parametrize("kwargs,field", [
    (dict(name="gale"), "preset"),
    (dict(name="light", spec="MIL-F-9999"), "spec"),
    (dict(name="light", altitude_m=1.0), "altitude_m"),
    (dict(name="light", altitude_m=400.0), "altitude_m"),
    (dict(name="light", altitude_m=-10.0), "altitude_m"),
    (dict(name="paper-indoor", altitude_m=float("nan")), "altitude_m"),
    (dict(name="moderate", airspeed_mps=0.0), "airspeed_mps"),
    (dict(name="severe", airspeed_mps=-3.0), "airspeed_mps"),
    (dict(name="paper-indoor", span_m=-1.0), "span_m"),
])
def test_preset_validation_names_field(kwargs, field):
    with pytest.raises(ConfigError) as ei:
        dryden_preset(**kwargs)
    assert ei.value.field == field and f"'{field}'" in str(ei.value)


def test_other_validation_names_field():
    sp = dryden_preset("paper-indoor")
    for call, field in ((lambda: discretize(sp, 0.0), "dt_s"), (lambda: discretize(sp, -1e-3), "dt_s"),
                        (lambda: simulate_dryden(sp, 1e-4, 1e-3, np.random.default_rng(0)), "duration_s"),
                        (lambda: DrydenSpec.from_dict({**_GOOD, "gust": 1}), "gust"),
                        (lambda: DrydenSpec.from_dict({k: v for k, v in _GOOD.items() if k != "span_m"}), "span_m")):
        with pytest.raises(ConfigError) as ei:
            call()
        assert ei.value.field == field and field in str(ei.value)


# ------------------------------------------------------------------------------------
# CLI
# ------------------------------------------------------------------------------------

def test_cli_writes_csv_json_plot(tmp_path, capsys):
    from octoftc.cli import main

    csv = tmp_path / "out" / "wind.csv"
    png = tmp_path / "out" / "wind.png"
    rc = main(["wind", "--preset", "light", "--altitude", "20", "--duration", "2", "--dt", "0.01", "--seed", "3",
               "--out", str(csv), "--plot", str(png)])
    assert rc == 0
    text = csv.read_text().splitlines()
    assert text[0] == CSV_COLUMNS
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert data.shape == (201, 7)
    meta = json.loads(csv.with_suffix(".json").read_text())
    assert list(meta) == SPEC_KEYS
    sp = dryden_preset("light", altitude_m=20.0)
    assert meta == sp.to_dict()
    t, y = simulate_dryden(sp, 2.0, 0.01, np.random.default_rng(3))
    np.testing.assert_allclose(data[:, 0], t, atol=1e-12)
    np.testing.assert_allclose(data[:, 1:], y, rtol=1e-10, atol=1e-14)
    assert png.stat().st_size > 10_000
    out = capsys.readouterr().out
    assert "peak gust" in out and "sigma" in out


@pytest.mark.parametrize("argv,field", [
    (["--preset", "hurricane"], "preset"),
    (["--preset", "light", "--altitude", "1000"], "altitude_m"),
    (["--airspeed", "-1"], "airspeed_mps"),
    (["--dt", "0"], "dt_s"),
    (["--duration", "-5"], "duration_s"),
    (["--spec", "MIL-X"], "spec"),
    (["--seed", "-1"], "seed"),
    (["--out", "wind.txt"], "out"),
])
def test_cli_invalid_input_exit_2(argv, field, capsys):
    from octoftc.cli import main

    assert main(["wind", *argv]) == 2
    err = capsys.readouterr().err
    assert f"'{field}'" in err


def test_cli_console_script_exit_code(tmp_path):
    exe = Path(sys.executable).with_name("octoftc")
    if not exe.exists():
        pytest.skip("console script not installed")
    r = subprocess.run([str(exe), "wind", "--preset", "nope"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "'preset'" in r.stderr
