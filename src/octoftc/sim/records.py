"""One declaration of what a run records: the log channels, the metric accumulators and
the metrics (with their units and Parquet types).

Everything else is generated from these tables: the column offsets the compiled loop
writes (module constants such as :data:`LOG_X`, frozen into the kernels by Numba), the
channel names and units of ``timeseries.nc``, the keys of ``metrics.json`` and the metric
columns of a sweep's Parquet schema. Adding a metric is one accumulator line, one metric
line and the line of the loop that accumulates it.
"""

from __future__ import annotations

import math
from typing import Callable, NamedTuple

import numpy as np

from ..plant.dynamics import STATE_NAMES, STATE_UNITS


class Block(NamedTuple):
    """A run of log columns: fixed names, or one per rotor (``per_rotor``: name pattern with {i})."""

    key: str
    names: tuple
    units: tuple
    description: str
    per_rotor: bool = False


#: The log, in column order: fixed blocks first, then the per-rotor blocks (n columns each).
LOG_BLOCKS = (
    Block(key="t", names=("t",), units=("s",), description="simulation time"),
    Block(key="x", names=STATE_NAMES, units=STATE_UNITS, description="true state"),
    Block(key="xm", names=tuple(n + "_meas" for n in STATE_NAMES), units=STATE_UNITS,
          description="measured state (D4 noise)"),
    Block(key="pos_d", names=("x_d", "y_d", "z_d"), units=("m",) * 3, description="reference position (NED)"),
    Block(key="vel_d", names=("vx_d", "vy_d", "vz_d"), units=("m/s",) * 3, description="reference velocity (NED)"),
    Block(key="att_d", names=("phi_d", "theta_d", "psi_d"), units=("rad",) * 3, description="attitude demand"),
    Block(key="diag", names=("s_phi", "s_theta", "s_x", "s_y", "s_z"), units=("rad/s", "rad/s", "m/s", "m/s", "m/s"),
          description="controller diagnostics (SMC: switching functions)"),
    Block(key="demand", names=("Fz_demand", "L_demand", "M_demand", "N_demand"), units=("N", "N m", "N m", "N m"),
          description="wrench demand"),
    Block(key="unalloc", names=("Fz_unallocated", "L_unallocated", "M_unallocated", "N_unallocated"),
          units=("N", "N m", "N m", "N m"), description="demand minus B W_reported u"),
    Block(key="wind", names=("wind_u", "wind_v", "wind_w", "gust_p", "gust_q", "gust_r"),
          units=("m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s"), description="air in body axes"),
    Block(key="mode", names=("mode",), units=("1",),
          description="control mode of the report (0 full, 1 no-yaw, 2 roll-only, 3 none)"),
    Block(key="fdi_version", names=("fdi_version",), units=("1",), description="fault-report version counter"),
    Block(key="speed", names=("rotor{i}_speed",), units=("rpm",),
          description="rotor speed (after lag and motor faults)", per_rotor=True),
    Block(key="w_true", names=("w_true{i}",), units=("1",), description="true effectiveness", per_rotor=True),
    Block(key="fdi_w", names=("fdi_w{i}",), units=("1",), description="reported effectiveness (the decision)",
          per_rotor=True),
    Block(key="fdi_w_hat", names=("fdi_w_hat{i}",), units=("1",), description="raw effectiveness estimate",
          per_rotor=True),
)

_off = 0
LOG_OFFSET: dict[str, int] = {}
_rotor_index = 0
LOG_ROTOR_BLOCK: dict[str, int] = {}
for _b in LOG_BLOCKS:
    if _b.per_rotor:
        LOG_ROTOR_BLOCK[_b.key] = _rotor_index
        _rotor_index += 1
    else:
        LOG_OFFSET[_b.key] = _off
        _off += len(_b.names)
LOG_FIXED = _off
N_ROTOR_BLOCKS = _rotor_index

# offsets the loop writes (Numba freezes module globals into the kernels)
LOG_T = LOG_OFFSET["t"]
LOG_X = LOG_OFFSET["x"]
LOG_XM = LOG_OFFSET["xm"]
LOG_PD = LOG_OFFSET["pos_d"]
LOG_VD = LOG_OFFSET["vel_d"]
LOG_ATT_D = LOG_OFFSET["att_d"]
LOG_DIAG = LOG_OFFSET["diag"]
LOG_DEMAND = LOG_OFFSET["demand"]
LOG_UNALLOC = LOG_OFFSET["unalloc"]
LOG_WIND = LOG_OFFSET["wind"]
LOG_MODE = LOG_OFFSET["mode"]
LOG_VERSION = LOG_OFFSET["fdi_version"]
LOG_SPEED = LOG_ROTOR_BLOCK["speed"]  # per-rotor block index: column = LOG_FIXED + block * n + i
LOG_W_TRUE = LOG_ROTOR_BLOCK["w_true"]
LOG_FDI_W = LOG_ROTOR_BLOCK["fdi_w"]
LOG_FDI_W_HAT = LOG_ROTOR_BLOCK["fdi_w_hat"]


def log_channels(n_rotors: int) -> list[tuple[str, str]]:
    """(name, unit) of every logged column, in the order the loop writes them."""
    fixed, rotor = [], []
    for b in LOG_BLOCKS:
        if b.per_rotor:
            rotor += [(b.names[0].format(i=i + 1), b.units[0]) for i in range(n_rotors)]
        else:
            fixed += list(zip(b.names, b.units))
    return fixed + rotor


def log_descriptions(n_rotors: int) -> dict[str, str]:
    out = {}
    for b in LOG_BLOCKS:
        names = [b.names[0].format(i=i + 1) for i in range(n_rotors)] if b.per_rotor else b.names
        for nm in names:
            out[nm] = b.description
    return out


# ---------------------------------------------------------------------------------------
# metric accumulators (sums and maxima the loop keeps step by step)
# ---------------------------------------------------------------------------------------

#: (name, size): size 'n' = one per rotor.
ACCUMULATORS = (
    ("n_after", 1), ("pos_sq", 1), ("pos_max", 1), ("z_sq", 1), ("s_in_max", 1), ("s_out_max", 1), ("r_sum", 1),
    ("r_abs_max", 1), ("phid_sum", 1), ("thetad_sum", 1), ("tilt_sq", 1), ("tilt_max", 1), ("wind_max", 1),
    ("gust_max", 1), ("sat_steps", 1), ("steps", 1), ("n_half", 1), ("mode_steps", 4), ("mode_last", 1),
    ("fdi_false_alarms", 1),
    ("rotor_sum_half", "n"), ("rotor_max", "n"),
    # FDI scoring against the truth (the loop knows it; the FDI stage does not):
    ("fdi_faulted", "n"),  # 1 once the rotor's true effectiveness dropped below 1
    ("fdi_delay", "n"),  # detection delay [s] after the true onset (-1 = not detected)
    ("fdi_wrong", "n"),  # 1 if a healthy rotor was also flagged when this one was detected
    ("fdi_flag", "n"),  # 1 while the report flags the rotor (w < 1)
    ("fdi_err_sq", "n"),  # sum of (reported w - w_true)^2 from 1 s after detection
    ("fdi_err_n", "n"),
)
_a = 0
ACC_OFFSET: dict[str, int] = {}
for _name, _size in ACCUMULATORS:
    if _size == "n":
        continue
    ACC_OFFSET[_name] = _a
    _a += _size
ACC_FIXED = _a
ACC_N_AFTER = ACC_OFFSET["n_after"]
ACC_POS_SQ = ACC_OFFSET["pos_sq"]
ACC_POS_MAX = ACC_OFFSET["pos_max"]
ACC_Z_SQ = ACC_OFFSET["z_sq"]
ACC_S_IN_MAX = ACC_OFFSET["s_in_max"]
ACC_S_OUT_MAX = ACC_OFFSET["s_out_max"]
ACC_R_SUM = ACC_OFFSET["r_sum"]
ACC_R_ABS_MAX = ACC_OFFSET["r_abs_max"]
ACC_PHID_SUM = ACC_OFFSET["phid_sum"]
ACC_THETAD_SUM = ACC_OFFSET["thetad_sum"]
ACC_TILT_SQ = ACC_OFFSET["tilt_sq"]
ACC_TILT_MAX = ACC_OFFSET["tilt_max"]
ACC_WIND_MAX = ACC_OFFSET["wind_max"]
ACC_GUST_MAX = ACC_OFFSET["gust_max"]
ACC_SAT_STEPS = ACC_OFFSET["sat_steps"]
ACC_STEPS = ACC_OFFSET["steps"]
ACC_N_HALF = ACC_OFFSET["n_half"]
ACC_MODE_STEPS = ACC_OFFSET["mode_steps"]
ACC_MODE_LAST = ACC_OFFSET["mode_last"]
ACC_FDI_FALSE = ACC_OFFSET["fdi_false_alarms"]
ACC_ROTOR = ACC_FIXED  # then n sums (second half), then n maxima (whole run)
_per_rotor = [name for name, size in ACCUMULATORS if size == "n"]
#: block index of each per-rotor accumulator: slot = ACC_FIXED + block * n + i
ACC_B_FAULTED = _per_rotor.index("fdi_faulted")
ACC_B_DELAY = _per_rotor.index("fdi_delay")
ACC_B_WRONG = _per_rotor.index("fdi_wrong")
ACC_B_FLAG = _per_rotor.index("fdi_flag")
ACC_B_ERR_SQ = _per_rotor.index("fdi_err_sq")
ACC_B_ERR_N = _per_rotor.index("fdi_err_n")
#: the effectiveness error is scored from this long after the detection [s] (issue 8: 1 s)
FDI_SETTLE_S = 1.0


def accumulator_size(n_rotors: int) -> int:
    return ACC_FIXED + sum(n_rotors for _, s in ACCUMULATORS if s == "n")


def new_accumulators(n_rotors: int) -> np.ndarray:
    acc = np.zeros(accumulator_size(n_rotors))
    acc[ACC_MODE_LAST] = -1.0
    acc[ACC_FIXED + ACC_B_DELAY * n_rotors: ACC_FIXED + (ACC_B_DELAY + 1) * n_rotors] = -1.0
    return acc


def _rotor_block(acc, block: int, n: int) -> np.ndarray:
    return acc[ACC_FIXED + block * n: ACC_FIXED + (block + 1) * n]


# ---------------------------------------------------------------------------------------
# metrics: key, unit, Parquet type, how it follows from the accumulators
# ---------------------------------------------------------------------------------------

class Metric(NamedTuple):
    key: str
    unit: str
    arrow: str  # 'f64', 'i64', 'list_f64'
    description: str
    value: Callable  # (acc, n) -> value


def _fin(x):
    return float(x) if x is not None and math.isfinite(x) else None


def _ratio(s, c):
    return s / c if c > 0 else math.nan


def _after(fn):
    return lambda a, n: _fin(fn(a, n)) if a[ACC_N_AFTER] > 0 else None


MODE_NAMES = ("full", "no-yaw", "roll-only", "none")

METRICS = (
    Metric(key="position_rms_error_m", unit="m", arrow="f64", description="3-D position error RMS after the climb",
           value=_after(lambda a, n: math.sqrt(a[ACC_POS_SQ] / a[ACC_N_AFTER]))),
    Metric(key="position_max_error_m", unit="m", arrow="f64", description="largest position error after the climb",
           value=_after(lambda a, n: a[ACC_POS_MAX])),
    Metric(key="altitude_rms_error_m", unit="m", arrow="f64", description="altitude error RMS after the climb",
           value=_after(lambda a, n: math.sqrt(a[ACC_Z_SQ] / a[ACC_N_AFTER]))),
    Metric(key="inner_s_max", unit="rad/s", arrow="f64",
           description="largest |diag[0:2]| after the climb (SMC: inner switching "
           "function; other kinds: their DIAG_NAMES)", value=_after(lambda a, n: a[ACC_S_IN_MAX])),
    Metric(key="outer_s_max", unit="m/s", arrow="f64",
           description="largest |diag[2:5]| after the climb (SMC: outer switching "
           "function; other kinds: their DIAG_NAMES)", value=_after(lambda a, n: a[ACC_S_OUT_MAX])),
    Metric(key="rotor_speed_mean_rpm", unit="rpm", arrow="list_f64",
           description="mean rotor speeds over the second half",
           value=lambda a, n: [_fin(_ratio(a[ACC_ROTOR + i], a[ACC_N_HALF])) for i in range(n)]),
    Metric(key="rotor_speed_max_rpm", unit="rpm", arrow="list_f64", description="largest rotor speeds over the run",
           value=lambda a, n: [float(a[ACC_ROTOR + n + i]) for i in range(n)]),
    Metric(key="yaw_rate_mean_dps", unit="deg/s", arrow="f64", description="mean yaw rate after the climb",
           value=_after(lambda a, n: math.degrees(a[ACC_R_SUM] / a[ACC_N_AFTER]))),
    Metric(key="yaw_rate_abs_max_dps", unit="deg/s", arrow="f64", description="largest |yaw rate| after the climb",
           value=_after(lambda a, n: math.degrees(a[ACC_R_ABS_MAX]))),
    Metric(key="roll_demand_abs_mean_deg", unit="deg", arrow="f64", description="mean |phi_d| after the climb",
           value=_after(lambda a, n: math.degrees(a[ACC_PHID_SUM] / a[ACC_N_AFTER]))),
    Metric(key="pitch_demand_abs_mean_deg", unit="deg", arrow="f64", description="mean |theta_d| after the climb",
           value=_after(lambda a, n: math.degrees(a[ACC_THETAD_SUM] / a[ACC_N_AFTER]))),
    Metric(key="tilt_rms_deg", unit="deg", arrow="f64", description="tilt RMS after the climb",
           value=_after(lambda a, n: math.degrees(math.sqrt(a[ACC_TILT_SQ] / a[ACC_N_AFTER])))),
    Metric(key="tilt_max_deg", unit="deg", arrow="f64", description="largest tilt after the climb",
           value=_after(lambda a, n: math.degrees(a[ACC_TILT_MAX]))),
    Metric(key="wind_speed_max_mps", unit="m/s", arrow="f64", description="largest gust speed",
           value=lambda a, n: float(a[ACC_WIND_MAX])),
    Metric(key="gust_rate_max_dps", unit="deg/s", arrow="f64", description="largest gust rate",
           value=lambda a, n: float(math.degrees(a[ACC_GUST_MAX]))),
    Metric(key="saturated_fraction", unit="1", arrow="f64", description="fraction of steps with a rotor at a bound",
           value=lambda a, n: float(_ratio(a[ACC_SAT_STEPS], a[ACC_STEPS])) if a[ACC_STEPS] > 0 else 0.0),
    Metric(key="mode_full_s", unit="s", arrow="f64", description="time flown in full mode", value=None),
    Metric(key="mode_no_yaw_s", unit="s", arrow="f64", description="time flown in no-yaw mode", value=None),
    Metric(key="mode_roll_only_s", unit="s", arrow="f64", description="time flown in roll-only mode", value=None),
    Metric(key="mode_none_s", unit="s", arrow="f64", description="time flown with no mode", value=None),
    Metric(key="fdi_faults", unit="1", arrow="i64", description="rotors whose true effectiveness fell below 1",
           value=lambda a, n: int(_rotor_block(a, ACC_B_FAULTED, n).sum())),
    Metric(key="fdi_detected", unit="1", arrow="i64", description="of those, how many the report flagged",
           value=lambda a, n: int(((_rotor_block(a, ACC_B_DELAY, n) >= 0)
                                   & (_rotor_block(a, ACC_B_FAULTED, n) > 0)).sum())),
    Metric(key="fdi_isolated", unit="1", arrow="i64",
           description="of those, how many with no healthy rotor flagged at the detection",
           value=lambda a, n: int(((_rotor_block(a, ACC_B_DELAY, n) >= 0)
                                   & (_rotor_block(a, ACC_B_WRONG, n) == 0)).sum())),
    Metric(key="fdi_delay_max_s", unit="s", arrow="f64", description="largest detection delay of the detected faults",
           value=lambda a, n: (float(_rotor_block(a, ACC_B_DELAY, n).max())
                               if (_rotor_block(a, ACC_B_DELAY, n) >= 0).any() else None)),
    Metric(key="fdi_false_alarms", unit="1", arrow="i64",
           description="reports of a rotor that was healthy at that time (rising edges)",
           value=lambda a, n: int(a[ACC_FDI_FALSE])),
    Metric(key="steps", unit="1", arrow="i64", description="steps flown", value=lambda a, n: int(a[ACC_STEPS])),
)


def fdi_events(acc: np.ndarray, n: int, onset_s, fault_w) -> list[dict]:
    """One record per true fault (metrics.json ``fdi.events``)."""
    delay = _rotor_block(acc, ACC_B_DELAY, n)
    faulted = _rotor_block(acc, ACC_B_FAULTED, n)
    wrong = _rotor_block(acc, ACC_B_WRONG, n)
    sq, cnt = _rotor_block(acc, ACC_B_ERR_SQ, n), _rotor_block(acc, ACC_B_ERR_N, n)
    out = []
    for i in range(n):
        if faulted[i] <= 0:
            continue
        det = delay[i] >= 0
        out.append({"rotor": i + 1, "onset_s": float(onset_s[i]), "effectiveness": float(fault_w[i]),
                    "detected_s": float(onset_s[i] + delay[i]) if det else None,
                    "delay_s": float(delay[i]) if det else None,
                    "isolated_correctly": bool(det and wrong[i] == 0),
                    "effectiveness_rms_error": float(math.sqrt(sq[i] / cnt[i])) if cnt[i] > 0 else None})
    return out
METRIC_NAMES = tuple(m.key for m in METRICS)


def metrics_from_accumulators(acc: np.ndarray, n_rotors: int, dt: float) -> dict:
    """Every numeric metric of :data:`METRICS` from the accumulator vector of a run."""
    out = {}
    for m in METRICS:
        if m.key.startswith("mode_") and m.key.endswith("_s"):
            i = MODE_NAMES.index(m.key[5:-2].replace("_", "-"))
            out[m.key] = float(acc[ACC_MODE_STEPS + i] * dt)
        else:
            out[m.key] = m.value(acc, n_rotors)
    return out


def mode_at_end(acc: np.ndarray) -> str:
    k = int(acc[ACC_MODE_LAST])
    return MODE_NAMES[k] if k >= 0 else MODE_NAMES[0]
