"""Offline replay: run a detector's step kernel over a recorded flight (a SimResult's log).

The log of :func:`octoftc.sim.engine.simulate` with ``log_every = 1`` holds, per control step
k, the measured state (``phi_meas`` ... ``z_e_meas``) that the controller saw and the rotor
speeds ``rotor{i}_speed`` it commanded at that step (no motor lag: the command). The FDI
stage of step k sees x_meas[k] and the commands of step k-1 (``meas.u_last``, the ones that
acted over the last step), so ``U[k] = speed[k-1]^2``.

Rotor-speed telemetry is not in today's log; :func:`synth_telemetry` makes it from the
commanded speeds and the true fault, for the two fault kinds of issue 8: ``propeller``
(the rotor keeps its commanded speed) and ``motor`` (it turns at sqrt(w) of its command),
with seeded Gaussian noise, a sample rate (zero-order hold) and a delay.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ..plant.dynamics import STATE_NAMES, plant_params
from ..sim.contracts import new_measured, new_report
from . import detector_module


class TelemetryConfig(BaseModel):
    """ESC rotor-speed telemetry for replays (issue 8: seeded noise, a rate and a delay)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    kind: str = Field("propeller", pattern="^(propeller|motor)$", description="fault kind the log stands for")
    sigma_rpm: float = Field(20.0, ge=0.0, le=1e4, allow_inf_nan=False, description="noise std [rpm]")
    rate_hz: float = Field(500.0, gt=0.0, le=1e5, allow_inf_nan=False, description="sample rate [Hz]")
    delay_s: float = Field(0.002, ge=0.0, le=1.0, allow_inf_nan=False, description="transport delay [s]")
    seed: int = Field(0, ge=0)


def log_arrays(result):
    """(t (N,), X (N, 12) measured state, U (N, n) previous commands Omega^2 [rpm^2])."""
    names = [c[0] for c in result.channels]
    if result.log.shape[0] == 0:
        raise ValueError("the SimResult has no log (run it with log_every = 1)")
    if result.scenario.log_every != 1:
        raise ValueError(f"replay needs log_every = 1, got {result.scenario.log_every}")
    t = result.log[:, names.index("t")]
    X = np.ascontiguousarray(result.log[:, [names.index(s + "_meas") for s in STATE_NAMES]])
    n = result.vehicle.n_rotors
    sp = result.log[:, [names.index(f"rotor{i + 1}_speed") for i in range(n)]]
    U = np.empty_like(sp)
    U[1:] = sp[:-1] ** 2
    U[0] = sp[0] ** 2
    return np.ascontiguousarray(t), X, np.ascontiguousarray(U)


def true_effectiveness(result, t: np.ndarray | None = None) -> np.ndarray:
    """(N, n) true effectiveness of the run's fault schedule (all ones before the onset)."""
    if t is None:
        t = log_arrays(result)[0]
    f = result.scenario.faults
    n = result.vehicle.n_rotors
    w = np.ones((t.shape[0], n))
    eff = np.asarray(f.effectiveness if f.effectiveness is not None else np.ones(n), float)
    w[t >= f.onset_s] = eff
    return w


def synth_telemetry(result, cfg: TelemetryConfig | None) -> np.ndarray:
    """(N, n) telemetry [rpm] for a replay; all NaN if ``cfg`` is None (telemetry off)."""
    t, _, U = log_arrays(result)
    n = U.shape[1]
    if cfg is None:
        return np.full((t.shape[0], n), np.nan)
    names = [c[0] for c in result.channels]
    sp = result.log[:, [names.index(f"rotor{i + 1}_speed") for i in range(n)]]
    w = true_effectiveness(result, t)
    actual = sp * np.sqrt(w) if cfg.kind == "motor" else sp.copy()
    dt = result.scenario.dt_s
    lag = int(round(cfg.delay_s / dt))
    hold = max(1, int(round(1.0 / (cfg.rate_hz * dt))))
    k = np.arange(t.shape[0])
    src = np.clip(((k - lag) // hold) * hold, 0, None)
    rng = np.random.default_rng(cfg.seed)
    noise = rng.standard_normal((t.shape[0], n)) * cfg.sigma_rpm
    return np.ascontiguousarray(np.abs(actual[src] + noise[src]))


@dataclass
class Replay:
    """A detector's output over a recorded flight, one row per control step."""

    t: np.ndarray  # (N,) s
    w_hat: np.ndarray  # (N, n) raw estimate
    w: np.ndarray  # (N, n) reported effectiveness
    version: np.ndarray  # (N,) int64
    stat: np.ndarray  # (N, 2) detector statistics (kalman: total chi-square, max single-rotor chi-square)
    w_true: np.ndarray  # (N, n)
    state: object  # the detector's State after the last step


def replay(kind: str, config, result, telemetry: TelemetryConfig | None = None) -> Replay:
    """Run detector ``kind`` with ``config`` over ``result``'s log (compiled, one call)."""
    mod = detector_module(kind)
    t, X, U = log_arrays(result)
    RPM = synth_telemetry(result, telemetry)
    veh = result.vehicle
    B = np.asarray(plant_params(veh, result.scenario.geometry).B)
    dt = result.scenario.dt_s
    params = mod.build(config, veh, dt, B)
    state = mod.init_state(params)
    n = veh.n_rotors
    meas = new_measured(n)
    rep = new_report(n)
    N = t.shape[0]
    W_HAT = np.zeros((N, n))
    W = np.zeros((N, n))
    VER = np.zeros(N, np.int64)
    STAT = np.zeros((N, 2))
    mod.run_log(params, state, X, U, RPM, float(t[0]), float(dt), meas, rep, W_HAT, W, VER, STAT)
    return Replay(t, W_HAT, W, VER, STAT, true_effectiveness(result, t), state)


def score_replay(rp: Replay, onset_s: float, rms_from_s: float = 1.0, rms_to_s: float = 5.0) -> dict:
    """Issue-8 scores of one replay.

    ``events``: one per truly faulty rotor (1-based), ``detected_s`` = first time its report
    drops below 1 after the onset (None if never), ``delay_s``, ``isolated_correctly`` (the
    first report change after the onset flags only truly faulty rotors and includes this one);
    ``false_alarms``: number of (rotor, episode) reports < 1 of a rotor healthy at that time;
    ``rms`` per faulty rotor: RMS of w_hat - w_true over [onset + rms_from_s, onset + rms_to_s].
    """
    t, w, wt = rp.t, rp.w, rp.w_true
    n = w.shape[1]
    faulty = [i for i in range(n) if wt[-1, i] < 1.0]
    flagged = w < 1.0
    fa = 0
    for i in range(n):
        bad = flagged[:, i] & (wt[:, i] >= 1.0)
        fa += int(np.count_nonzero(np.diff(np.concatenate([[0], bad.astype(np.int8)])) == 1))
    after = t >= onset_s
    first_change = None
    if np.any(after & flagged.any(axis=1)):
        k = int(np.flatnonzero(after & flagged.any(axis=1))[0])
        first_change = set(np.flatnonzero(flagged[k]).tolist())
    events = []
    win = (t >= onset_s + rms_from_s) & (t <= onset_s + rms_to_s)
    for i in faulty:
        ks = np.flatnonzero(after & flagged[:, i])
        det = float(t[ks[0]]) if ks.size else None
        iso = bool(first_change is not None and i in first_change and first_change <= set(faulty))
        rms = float(np.sqrt(np.mean((rp.w_hat[win, i] - wt[win, i]) ** 2))) if win.any() else None
        events.append({"rotor": i + 1, "onset_s": onset_s, "detected_s": det,
                       "delay_s": None if det is None else det - onset_s, "isolated_correctly": iso,
                       "w_true": float(wt[-1, i]), "rms": rms,
                       "reported_final": float(w[-1, i])})
    return {"events": events, "false_alarms": fa, "min_w_hat_healthy": float(
        min((rp.w_hat[:, i][wt[:, i] >= 1.0].min() for i in range(n)), default=1.0))}
