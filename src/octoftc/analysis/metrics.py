"""Statistics of a run's time series for the report (the metrics themselves are declared
once in :mod:`octoftc.sim.records` and computed by ``SimResult.metrics``)."""

from __future__ import annotations


import numpy as np

from ..sim.engine import METRIC_KEYS  # noqa: F401  (the keys of metrics.json, declared in sim/records.py)


def log_stats(res) -> dict:
    """Extra statistics from a run's time series (needs log_every > 0), for the report.

    Windows are explicit in the names: ``_all`` = the whole run, ``_after`` = after the climb.
    """
    if res.log.shape[0] == 0:
        return {}
    sc = res.scenario
    t = res.channel("t")
    after = t >= (sc.after_s if sc.after_s is not None else sc.trajectory.climb_s)
    n = res.vehicle.n_rotors
    out = {}
    s_in = np.abs(np.column_stack([res.channel("s_phi"), res.channel("s_theta")])).max(axis=1)
    s_out = np.abs(np.column_stack([res.channel(f"s_{a}") for a in "xyz"])).max(axis=1)
    for name, s in (("inner", s_in), ("outer", s_out)):
        k = int(np.argmax(s))
        out[f"{name}_s_max_all"] = float(s[k])
        out[f"{name}_s_max_all_time_s"] = float(t[k])
    if after.any():
        e_phi = res.channel("phi")[after] - res.channel("phi_d")[after]
        e_th = res.channel("theta")[after] - res.channel("theta_d")[after]
        out["roll_tracking_rms_deg"] = float(np.degrees(np.sqrt(np.mean(e_phi**2))))
        out["pitch_tracking_rms_deg"] = float(np.degrees(np.sqrt(np.mean(e_th**2))))
        for ch in ("Fz", "L", "M", "N"):
            out[f"{ch}_unallocated_rms_after"] = float(np.sqrt(np.mean(res.channel(f"{ch}_unallocated")[after] ** 2)))
    speeds = np.column_stack([res.channel(f"rotor{i + 1}_speed") for i in range(n)])
    out["rotor_speed_mean_all_rpm"] = speeds.mean(axis=0).tolist()
    out["rotor_nonzero_fraction"] = (speeds > 0).mean(axis=0).tolist()
    out["wind_axis_max_mps"] = [float(np.abs(res.channel(f"wind_{a}")).max()) for a in "uvw"]
    out["gust_axis_max_dps"] = [float(np.degrees(np.abs(res.channel(f"gust_{a}")).max())) for a in "pqr"]
    return out
