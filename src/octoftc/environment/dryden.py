"""Dryden continuous turbulence: MIL-F-8785C and MIL-HDBK-1797 shaping filters (note D3).

The model
---------
Six outputs, in this order, in the *turbulence frame* (see "Frame" below)::

    y = (u, v, w [m/s], p, q, r [rad/s])

Each is white noise passed through the spec's forming filter (Laplace variable ``s``,
airspeed ``V`` [m/s], span ``b`` [m], scale lengths ``L`` [m], intensities ``sigma`` [m/s]).

MIL-F-8785C (sec. 3.7, atmospheric disturbances; as tabulated in the MathWorks
"Dryden Wind Turbulence Model (Continuous)" documentation)::

    H_u(s) = sigma_u sqrt(2 L_u / (pi V))            / (1 + (L_u/V) s)
    H_v(s) = sigma_v sqrt(  L_v / (pi V)) (1 + sqrt(3) (L_v/V) s) / (1 + (L_v/V) s)^2
    H_w(s) = sigma_w sqrt(  L_w / (pi V)) (1 + sqrt(3) (L_w/V) s) / (1 + (L_w/V) s)^2
    H_p(s) = sigma_w sqrt(0.8/V) (pi/(4b))^(1/6) / (L_w^(1/3) (1 + (4b/(pi V)) s))

MIL-HDBK-1797 (same u; v, w and p written with 2 L_v, 2 L_w)::

    H_v(s) = sigma_v sqrt(2 L_v / (pi V)) (1 + 2 sqrt(3) (L_v/V) s) / (1 + 2 (L_v/V) s)^2
    H_w(s) = sigma_w sqrt(2 L_w / (pi V)) (1 + 2 sqrt(3) (L_w/V) s) / (1 + 2 (L_w/V) s)^2
    H_p(s) = sigma_w sqrt(0.8/V) (pi/(4b))^(1/6) / ((2 L_w)^(1/3) (1 + (4b/(pi V)) s))

Both specs (the angular rates are filtered *gradients* of w and v)::

    H_q(s) = S_Q (s/V) / (1 + (4b/(pi V)) s) * H_w(s)     q driven by w's noise
    H_r(s) = S_R (s/V) / (1 + (3b/(pi V)) s) * H_v(s)     r driven by v's noise

The rate spectra are printed with ``+-`` / ``-+`` signs: the sign of H_q and H_r depends on
how the gust rates are defined. This module uses ``S_Q = -1``, ``S_R = +1``, i.e.
q_g = -dw_g/dx, r_g = +dv_g/dx (and p_g = +dw_g/dy), with d/dx = (1/V) d/dt in the frozen
field. It follows from rigid-body kinematics: a point at body x moves relative to the air
by ``-(q + dw_g/dx) x`` vertically and ``(r - dv_g/dx) x`` laterally, so with these
signs ``omega_body - omega_gust`` is the rotation of the vehicle relative to the air, which
is what the plant's damping ``M = -D_r (omega - omega_gust)`` (note D1) assumes. The sign
changes no spectrum and no variance, only the sign of the q-w and r-v cross-correlation.

Spectrum convention (the usual trap)
------------------------------------
``Phi(omega) = |H(j omega)|^2`` is the spec's *one-sided* PSD in omega [rad/s]:
``integral_0^inf Phi(omega) d omega = sigma^2`` for u, v, w. A filter ``H`` fed with
unit-intensity white noise (E[n(t) n(t')] = delta(t - t')) gives the variance
``(1/pi) integral_0^inf |H|^2 d omega = sigma^2 / pi``; the filters are therefore driven
by white noise of intensity ``pi`` (equivalently: ``sqrt(pi) H`` by unit-intensity noise).
This is done inside the continuous model, and the discretisation is exact, so the sample
variance is the requested ``sigma^2`` for any step. (Feeding ``H`` with N(0, 1) samples
without the 1/sqrt(dt) factor is the other common bug: at dt = 1 ms it returns
sqrt(1e-3) = 3 % of sigma.)

State space and exact discretisation
------------------------------------
One block-diagonal, lower-triangular model of 8 states driven by 4 noises:

=====  ======================================  ===========
state  meaning                                 noise
=====  ======================================  ===========
0      u  (first-order lag)                    n_u
1-2    v  (two lags in cascade), 3: r filter   n_v
4-5    w  (two lags in cascade), 6: q filter   n_w
7      p  (first-order lag)                    n_p
=====  ======================================  ===========

Each block is discretised exactly for the step ``dt``: ``Ad = expm(A dt)`` and the
noise covariance ``Qd = int_0^dt expm(A t) B B^T expm(A^T t) dt`` by Van Loan's
method; ``Ld`` is the symmetric square root of ``Qd`` from an eigen-decomposition
(negative round-off eigenvalues clipped), so a near-singular ``Qd`` (small dt, long time
constants) is handled. Then ``x_{k+1} = Ad x_k + Ld n_k`` with ``n_k ~ N(0, I_8)`` and
``y_k = C x_k`` are samples of the continuous process: the variance and the spectrum do
not depend on dt except through sampling (aliasing above fs/2).

Frame
-----
The outputs are in the turbulence frame, which this library takes as the earth-fixed
axes for hover: u along x_e (north), v along y_e (east), w along z_e (down; w > 0 is a
downdraft); p, q, r are the equivalent rotation rates about the same axes. The
simulation engine rotates both triples into body axes.

Low-altitude intensities and scale lengths (h in feet inside the formulas; API in metres)
-----------------------------------------------------------------------------------------
MIL-F-8785C (fig. 10, 11) for 10 ft <= h <= 1000 ft::

    L_w = h,  L_u = L_v = h / (0.177 + 0.000823 h)^1.2
    sigma_w = 0.1 W20,  sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4

with the wind speed at 20 ft ``W20`` = 15 kt (light), 30 kt (moderate), 45 kt (severe).
MIL-HDBK-1797 uses the same physical turbulence written as ``2 L_w = h`` and
``L_u = 2 L_v = h / (0.177 + 0.000823 h)^1.2``: L_w = h/2, L_v = L_u/2.

Airspeed near hover
-------------------
The filters turn spatial frequency into time through Taylor's frozen-turbulence
hypothesis, omega = V Omega, so they need V > 0. For a vehicle that hovers in a mean wind
the field is carried past it at the mean-wind speed. The spec presets therefore take V as
the mean wind at the altitude from the logarithmic wind-shear profile of MIL-F-8785C
(``W(h) = W20 ln(h/z0) / ln(20 ft/z0)``, z0 = 0.15 ft for Category C flight phases), never
less than
``AIRSPEED_FLOOR_MPS`` = 1 m/s. Pass ``airspeed_mps`` to set
``V = |velocity relative to the mean air|`` yourself. The variances do not depend on V;
V sets the time scale only.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any, NamedTuple

import numpy as np
from scipy import integrate, linalg

from .._numba import kernel
from ..errors import ConfigError

__all__ = [
    "SPECS", "WIND_PRESETS", "OUTPUT_NAMES", "OUTPUT_UNITS", "N_STATES", "N_NOISE",
    "AIRSPEED_FLOOR_MPS", "DEFAULT_ALTITUDE_M", "DEFAULT_SPAN_M", "PAPER_INDOOR_SPAN_M",
    "DrydenSpec", "DrydenDiscrete", "dryden_preset", "state_space", "discretize",
    "dryden_step", "dryden_initial_state", "stationary_covariance", "simulate_dryden",
    "dryden_psd", "dryden_variance",
]

SPECS = ("MIL-F-8785C", "MIL-HDBK-1797")
WIND_PRESETS = ("paper-indoor", "light", "moderate", "severe", "none")
OUTPUT_NAMES = ("u", "v", "w", "p", "q", "r")
OUTPUT_UNITS = ("m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s")

#: Number of filter states and of white-noise draws per step (``len(noise_buf)``).
N_STATES = 8
N_NOISE = 8

#: Sign of the q and r filters (see module docstring: q_g = -dw/dx, r_g = +dv/dx).
S_Q = -1.0
S_R = 1.0

FT_M = 0.3048
KT_MPS = 1852.0 / 3600.0

#: Low-altitude model range of the specs [m] (10 ft to 1000 ft).
ALTITUDE_MIN_M = 10.0 * FT_M
ALTITUDE_MAX_M = 1000.0 * FT_M
#: Lowest airspeed the presets choose by themselves [m/s] (the filters need V > 0).
AIRSPEED_FLOOR_MPS = 1.0
#: Altitude of the spec presets when none is given [m] (the paper's flight altitude).
DEFAULT_ALTITUDE_M = 10.0
#: Span b of the spec presets when none is given [m]: the Storm Drone 8 rotor-tip span,
#: 2 (arm + propeller radius) = 2 (0.21 + 0.11) m.
DEFAULT_SPAN_M = 0.64
#: Span of ``paper-indoor`` [m], fitted so that the rate intensities match Fig. 3
#: (RMS of sigma_p, sigma_q, sigma_r = 1.3 deg/s; docs/wind.md).
PAPER_INDOOR_SPAN_M = 4.2
#: Roughness length of the MIL-F-8785C wind-shear (mean-wind) profile, Category C [m].
ROUGHNESS_LENGTH_M = 0.15 * FT_M
#: Wind speed at 20 ft for the spec severities [m/s] (MIL-F-8785C fig. 11).
W20_MPS = {"light": 15.0 * KT_MPS, "moderate": 30.0 * KT_MPS, "severe": 45.0 * KT_MPS}

_PAPER_INDOOR = dict(sigma_mps=0.13, length_u_m=10.0, length_v_m=10.0, length_w_m=5.0, airspeed_mps=1.0)


def _check_number(field: str, value: Any, *, minimum: float, strict: bool, unit: str, source: str = "wind") -> float:
    allowed = f"a finite number {'>' if strict else '>='} {minimum:g} [{unit}]"
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ConfigError(f"{source}: field '{field}' = {value!r} is invalid: must be {allowed}",
                          field=field, value=value)
    v = float(value)
    if not math.isfinite(v) or (v <= minimum if strict else v < minimum):
        raise ConfigError(f"{source}: field '{field}' = {value!r} is invalid: must be {allowed}",
                          field=field, value=value)
    return v


@dataclass(frozen=True)
class DrydenSpec:
    """A resolved Dryden model: which spec's filters, intensities, scale lengths, V and b.

    Parameters
    ----------
    spec : {"MIL-F-8785C", "MIL-HDBK-1797"}
        Which set of forming filters (they differ in the v, w, p forms and in what the
        scale lengths mean; see the module docstring).
    sigma_u_mps, sigma_v_mps, sigma_w_mps : float
        Turbulence intensities (standard deviations) [m/s], >= 0.
    length_u_m, length_v_m, length_w_m : float
        Scale lengths L_u, L_v, L_w [m] *as defined by* ``spec``, > 0.
    airspeed_mps : float
        V: speed of the vehicle relative to the mean air [m/s], > 0 (see "Airspeed near
        hover" in the module docstring).
    span_m : float
        b: span used by the p, q, r filters [m], > 0.

    Raises
    ------
    ConfigError
        If a value is out of range; ``field`` names it.
    """

    spec: str
    sigma_u_mps: float
    sigma_v_mps: float
    sigma_w_mps: float
    length_u_m: float
    length_v_m: float
    length_w_m: float
    airspeed_mps: float
    span_m: float

    def __post_init__(self) -> None:
        if self.spec not in SPECS:
            raise ConfigError(f"wind: field 'spec' = {self.spec!r} is invalid: must be one of {', '.join(SPECS)}",
                              field="spec", value=self.spec)
        for f in ("sigma_u_mps", "sigma_v_mps", "sigma_w_mps"):
            object.__setattr__(self, f, _check_number(f, getattr(self, f), minimum=0.0, strict=False, unit="m/s"))
        for f in ("length_u_m", "length_v_m", "length_w_m", "span_m"):
            object.__setattr__(self, f, _check_number(f, getattr(self, f), minimum=0.0, strict=True, unit="m"))
        object.__setattr__(self, "airspeed_mps",
                           _check_number("airspeed_mps", self.airspeed_mps, minimum=0.0, strict=True, unit="m/s"))

    def to_dict(self) -> dict:
        """The nine fields as a plain dict (JSON-ready; the keys of :class:`DrydenSpec`)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "DrydenSpec":
        """Inverse of :meth:`to_dict`; unknown or missing keys raise :class:`ConfigError`."""
        names = [f.name for f in fields(cls)]
        extra = sorted(set(d) - set(names))
        if extra:
            raise ConfigError(f"wind: unknown key '{extra[0]}' (allowed: {', '.join(names)})", field=extra[0])
        missing = [n for n in names if n not in d]
        if missing:
            raise ConfigError(f"wind: missing key '{missing[0]}' (required: {', '.join(names)})", field=missing[0])
        return cls(**{n: d[n] for n in names})


def _mean_wind_mps(w20_mps: float, altitude_m: float) -> float:
    """MIL-F-8785C wind-shear log profile: W(h) = W20 ln(h/z0) / ln(20 ft/z0)."""
    z0 = ROUGHNESS_LENGTH_M
    return w20_mps * math.log(altitude_m / z0) / math.log(20.0 * FT_M / z0)


def dryden_preset(name: str, altitude_m: float | None = None, airspeed_mps: float | None = None,
                  span_m: float | None = None, spec: str | None = None) -> DrydenSpec:
    """Resolve a named wind preset into a :class:`DrydenSpec`.

    Parameters
    ----------
    name : str
        One of :data:`WIND_PRESETS`:

        ``"paper-indoor"``
            The paper's "light", indoor setting (note D3): MIL-F-8785C, V = 1 m/s,
            L_u = L_v = 10 m, L_w = 5 m, sigma = 0.13 m/s per axis, b =
            :data:`PAPER_INDOOR_SPAN_M`. Fixed scale lengths: ``altitude_m`` is checked
            but not used.
        ``"light"``, ``"moderate"``, ``"severe"``
            The low-altitude formulas of the spec at ``altitude_m`` with W20 = 15, 30,
            45 kt.
        ``"none"``
            Zero intensities (the outputs are exactly 0).
    altitude_m : float, optional
        Height above ground [m], 3.048 m to 304.8 m (10-1000 ft, the low-altitude model;
        outside it a :class:`ConfigError` is raised, nothing is clamped). Default
        :data:`DEFAULT_ALTITUDE_M` (10 m).
    airspeed_mps : float, optional
        V [m/s], > 0. Default: 1 m/s for ``paper-indoor`` and ``none``; for the spec
        presets the mean wind at ``altitude_m`` from the MIL-F-8785C log profile, floored
        at :data:`AIRSPEED_FLOOR_MPS`.
    span_m : float, optional
        b [m], > 0. Default :data:`PAPER_INDOOR_SPAN_M` for ``paper-indoor`` and ``none``,
        :data:`DEFAULT_SPAN_M` (the vehicle's rotor-tip span) for the spec presets.
    spec : {"MIL-F-8785C", "MIL-HDBK-1797"}, optional
        Default MIL-F-8785C. For ``paper-indoor`` with MIL-HDBK-1797 the lengths are
        re-expressed in 1797's definition (L_v = 5 m, L_w = 2.5 m): the same spectra.

    Returns
    -------
    DrydenSpec

    Raises
    ------
    ConfigError
        Unknown preset (``field="preset"``) or spec (``"spec"``), altitude out of range
        (``"altitude_m"``), non-positive airspeed or span.
    """
    if name not in WIND_PRESETS:
        raise ConfigError(f"wind: field 'preset' = {name!r} is invalid: must be one of {', '.join(WIND_PRESETS)}",
                          field="preset", value=name)
    spec = "MIL-F-8785C" if spec is None else spec
    if spec not in SPECS:
        raise ConfigError(f"wind: field 'spec' = {spec!r} is invalid: must be one of {', '.join(SPECS)}",
                          field="spec", value=spec)
    if altitude_m is None:
        h_m = DEFAULT_ALTITUDE_M
    else:
        h_m = _check_number("altitude_m", altitude_m, minimum=0.0, strict=True, unit="m")
        if not ALTITUDE_MIN_M <= h_m <= ALTITUDE_MAX_M:
            raise ConfigError(
                f"wind: field 'altitude_m' = {altitude_m!r} is invalid: the low-altitude Dryden model of "
                f"MIL-F-8785C / MIL-HDBK-1797 is defined for 10 ft <= h <= 1000 ft, i.e. "
                f"{ALTITUDE_MIN_M:g} m to {ALTITUDE_MAX_M:g} m (medium/high altitude is not implemented; "
                f"no clamping is done)", field="altitude_m", value=altitude_m)
    if airspeed_mps is not None:
        airspeed_mps = _check_number("airspeed_mps", airspeed_mps, minimum=0.0, strict=True, unit="m/s")
    if span_m is not None:
        span_m = _check_number("span_m", span_m, minimum=0.0, strict=True, unit="m")

    if name in ("paper-indoor", "none"):
        p = _PAPER_INDOOR
        sig = p["sigma_mps"] if name == "paper-indoor" else 0.0
        lu, lv, lw = p["length_u_m"], p["length_v_m"], p["length_w_m"]
        if spec == "MIL-HDBK-1797":
            lv, lw = lv / 2.0, lw / 2.0
        return DrydenSpec(spec, sig, sig, sig, lu, lv, lw,
                          p["airspeed_mps"] if airspeed_mps is None else airspeed_mps,
                          PAPER_INDOOR_SPAN_M if span_m is None else span_m)

    h_ft = h_m / FT_M
    k = 0.177 + 0.000823 * h_ft
    w20 = W20_MPS[name]
    sigma_w = 0.1 * w20
    sigma_uv = sigma_w / k ** 0.4
    lu_ft = h_ft / k ** 1.2
    if spec == "MIL-F-8785C":
        lu, lv, lw = lu_ft * FT_M, lu_ft * FT_M, h_m
    else:
        lu, lv, lw = lu_ft * FT_M, 0.5 * lu_ft * FT_M, 0.5 * h_m
    if airspeed_mps is None:
        airspeed_mps = max(AIRSPEED_FLOOR_MPS, _mean_wind_mps(w20, h_m))
    return DrydenSpec(spec, sigma_uv, sigma_uv, sigma_w, lu, lv, lw, airspeed_mps,
                      DEFAULT_SPAN_M if span_m is None else span_m)


# ---------------------------------------------------------------------------------------
# Continuous model
# ---------------------------------------------------------------------------------------

def _filter_constants(spec: DrydenSpec) -> dict:
    """Gains and time constants of the forming filters, from the spec formulas.

    Gains include the sqrt(pi) of the unit-intensity drive (module docstring)."""
    V, b = spec.airspeed_mps, spec.span_m
    rpi = math.sqrt(math.pi)
    c = {}
    c["Ku"] = rpi * spec.sigma_u_mps * math.sqrt(2.0 * spec.length_u_m / (math.pi * V))
    c["Tu"] = spec.length_u_m / V
    if spec.spec == "MIL-F-8785C":
        for ax, L, sig in (("v", spec.length_v_m, spec.sigma_v_mps), ("w", spec.length_w_m, spec.sigma_w_mps)):
            c["K" + ax] = rpi * sig * math.sqrt(L / (math.pi * V))
            c["a" + ax] = math.sqrt(3.0) * L / V   # lead time constant
            c["T" + ax] = L / V                    # double-lag time constant
        lw_p = spec.length_w_m
    else:
        for ax, L, sig in (("v", spec.length_v_m, spec.sigma_v_mps), ("w", spec.length_w_m, spec.sigma_w_mps)):
            c["K" + ax] = rpi * sig * math.sqrt(2.0 * L / (math.pi * V))
            c["a" + ax] = 2.0 * math.sqrt(3.0) * L / V
            c["T" + ax] = 2.0 * L / V
        lw_p = 2.0 * spec.length_w_m
    c["Kp"] = rpi * spec.sigma_w_mps * math.sqrt(0.8 / V) * (math.pi / (4.0 * b)) ** (1.0 / 6.0) / lw_p ** (1.0 / 3.0)
    c["Tp"] = 4.0 * b / (math.pi * V)
    c["Tq"] = 4.0 * b / (math.pi * V)
    c["Tr"] = 3.0 * b / (math.pi * V)
    return c


def _blocks(spec: DrydenSpec) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The four blocks (A, B, C_block) with C_block of shape (6, n_block)."""
    c = _filter_constants(spec)
    V = spec.airspeed_mps
    # u: x' = (-x + Ku n_u) / Tu, u = x
    Au = np.array([[-1.0 / c["Tu"]]])
    Bu = np.array([[c["Ku"] / c["Tu"]]])
    Cu = np.zeros((6, 1))
    Cu[0, 0] = 1.0

    def lead_lag_rate(K, a, T, Tg, sgn, row_lin, row_rate):
        # K (1 + a s)/(1 + T s)^2 = K [(a/T)/(1 + T s) + (1 - a/T)/(1 + T s)^2]
        #   x1' = (-x1 + K n)/T, x2' = (x1 - x2)/T, y = (a/T) x1 + (1 - a/T) x2
        # rate = sgn (s/V)/(1 + Tg s) y = sgn/(V Tg) (y - z), z' = (y - z)/Tg
        c0, c1 = a / T, 1.0 - a / T
        A = np.array([[-1.0 / T, 0.0, 0.0],
                      [1.0 / T, -1.0 / T, 0.0],
                      [c0 / Tg, c1 / Tg, -1.0 / Tg]])
        B = np.array([[K / T], [0.0], [0.0]])
        C = np.zeros((6, 3))
        C[row_lin] = (c0, c1, 0.0)
        C[row_rate] = np.array([c0, c1, -1.0]) * (sgn / (V * Tg))
        return A, B, C

    blk_v = lead_lag_rate(c["Kv"], c["av"], c["Tv"], c["Tr"], S_R, 1, 5)
    blk_w = lead_lag_rate(c["Kw"], c["aw"], c["Tw"], c["Tq"], S_Q, 2, 4)
    Ap = np.array([[-1.0 / c["Tp"]]])
    Bp = np.array([[c["Kp"] / c["Tp"]]])
    Cp = np.zeros((6, 1))
    Cp[3, 0] = 1.0
    return [(Au, Bu, Cu), blk_v, blk_w, (Ap, Bp, Cp)]


def state_space(spec: DrydenSpec) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Continuous model ``x' = A x + B n``, ``y = C x`` driven by unit-intensity white noise.

    Returns
    -------
    A : (8, 8) ndarray [1/s]
        Block-diagonal and lower triangular (state table in the module docstring).
    B : (8, 4) ndarray
        Columns: the noises n_u, n_v, n_w, n_p (intensity 1; ``sqrt(pi)`` is inside B).
    C : (6, 8) ndarray
        Outputs (u, v, w [m/s], p, q, r [rad/s]).

    Notes
    -----
    ``C (jwI - A)^-1 B B^T (jwI - A)^-H C^T / pi`` equals the spec spectrum ``|H(jw)|^2``
    (see :func:`dryden_psd`).
    """
    blocks = _blocks(spec)
    A = linalg.block_diag(*[b[0] for b in blocks])
    B = linalg.block_diag(*[b[1] for b in blocks])
    C = np.hstack([b[2] for b in blocks])
    return A, B, C


# ---------------------------------------------------------------------------------------
# Exact discretisation
# ---------------------------------------------------------------------------------------

class DrydenDiscrete(NamedTuple):
    """Exact discrete model for one step ``dt``: ``x+ = Ad x + Ld n``, ``y = C x``.

    Attributes
    ----------
    Ad : (8, 8) ndarray
        ``expm(A dt)``; lower triangular (the kernel updates ``x`` in place, last row first).
    Ld : (8, 8) ndarray
        Square root of the step noise covariance, ``Ld Ld^T = Qd``; n ~ N(0, I_8).
    C : (6, 8) ndarray
        Output map to (u, v, w [m/s], p, q, r [rad/s]) in the turbulence frame.
    """

    Ad: np.ndarray
    Ld: np.ndarray
    C: np.ndarray


def _psd_sqrt(Q: np.ndarray) -> np.ndarray:
    """Symmetric square root of a symmetric positive semi-definite matrix (eigh; round-off
    negative eigenvalues clipped to 0). Robust where Cholesky fails (near-singular Q)."""
    Q = 0.5 * (Q + Q.T)
    if not np.any(Q):
        return np.zeros_like(Q)
    lam, U = linalg.eigh(Q)
    lam = np.clip(lam, 0.0, None)
    S = (U * np.sqrt(lam)) @ U.T
    return 0.5 * (S + S.T)


def _discretize_block(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    n = A.shape[0]
    BBt = B @ B.T
    if float(np.max(np.abs(np.diag(A)))) * dt > 20.0:
        # dt much longer than the time constant: Van Loan's expm(-A dt) would overflow
        # precision; Qd = P - Ad P Ad^T has no cancellation here (Ad ~ 0).
        Ad = linalg.expm(A * dt)
        P = linalg.solve_continuous_lyapunov(A, -BBt)
        Qd = P - Ad @ P @ Ad.T
    else:
        M = np.zeros((2 * n, 2 * n))
        M[:n, :n] = -A
        M[:n, n:] = BBt
        M[n:, n:] = A.T
        F = linalg.expm(M * dt)
        Ad = F[n:, n:].T
        Qd = Ad @ F[:n, n:]
    Ad = np.tril(Ad)  # exact: A is lower triangular; removes round-off above the diagonal
    return Ad, 0.5 * (Qd + Qd.T)


def discretize(spec: DrydenSpec, dt: float) -> DrydenDiscrete:
    """Exact (matrix-exponential / Van Loan) discretisation of the Dryden model for step ``dt``.

    Parameters
    ----------
    spec : DrydenSpec
    dt : float
        Step [s], > 0.

    Returns
    -------
    DrydenDiscrete
        ``Ad`` (8, 8), ``Ld`` (8, 8), ``C`` (6, 8), C-contiguous float64, read-only.
    """
    if not isinstance(spec, DrydenSpec):
        raise ConfigError(f"wind: expected a DrydenSpec, got {type(spec).__name__}", field="spec", value=spec)
    dt = _check_number("dt_s", dt, minimum=0.0, strict=True, unit="s")
    blocks = _blocks(spec)
    Ads, Lds = [], []
    for A, B, _ in blocks:
        Ad, Qd = _discretize_block(A, B, dt)
        Ads.append(Ad)
        Lds.append(_psd_sqrt(Qd))
    C = np.hstack([b[2] for b in blocks])
    out = {}
    for name, M in (("Ad", linalg.block_diag(*Ads)), ("Ld", linalg.block_diag(*Lds)), ("C", C)):
        M = np.ascontiguousarray(M, dtype=np.float64)
        if not np.all(np.isfinite(M)):
            raise ConfigError(f"wind: discretisation with dt_s = {dt!r} is not finite for {spec}", field="dt_s",
                              value=dt)
        M.setflags(write=False)
        out[name] = M
    return DrydenDiscrete(**out)


def stationary_covariance(D: DrydenDiscrete) -> np.ndarray:
    """Stationary state covariance P of the discrete model: ``P = Ad P Ad^T + Ld Ld^T``, (8, 8).

    With the exact discretisation it equals the continuous one (``A P + P A^T + B B^T = 0``).
    """
    Ad = np.asarray(D.Ad, dtype=float)
    Q = np.asarray(D.Ld, dtype=float) @ np.asarray(D.Ld, dtype=float).T
    if not np.any(Q):
        return np.zeros_like(Q)
    P = linalg.solve_discrete_lyapunov(Ad, Q)
    return 0.5 * (P + P.T)


def dryden_initial_state(D: DrydenDiscrete, rng: np.random.Generator) -> np.ndarray:
    """Draw the initial filter state from the stationary distribution, x0 ~ N(0, P).

    Then the outputs are stationary from t = 0 (their variance is sigma^2 at every step,
    with no start-up transient from a zero state; the paper applies the wind from t = 0).

    Parameters
    ----------
    D : DrydenDiscrete
    rng : numpy.random.Generator
        Consumes exactly ``N_STATES`` (8) standard normal draws, also when P = 0.

    Returns
    -------
    x0 : (8,) ndarray, float64, writable (the state :func:`dryden_step` advances in place).
    """
    S = _stationary_sqrt(D)
    z = rng.standard_normal(S.shape[0])
    return np.ascontiguousarray(S @ z)


_SQRT_CACHE: dict[bytes, np.ndarray] = {}


def _stationary_sqrt(D: DrydenDiscrete) -> np.ndarray:
    """P^(1/2) of :func:`stationary_covariance`, computed once per discrete model (keyed on the
    bytes of Ad and Ld): a Lyapunov solve and an eigendecomposition cost about 1.5 ms, which
    every episode reset of a Gymnasium environment would otherwise pay again."""
    key = np.asarray(D.Ad, dtype=float).tobytes() + np.asarray(D.Ld, dtype=float).tobytes()
    S = _SQRT_CACHE.get(key)
    if S is None:
        if len(_SQRT_CACHE) > 256:
            _SQRT_CACHE.clear()
        S = _psd_sqrt(stationary_covariance(D))
        S.setflags(write=False)
        _SQRT_CACHE[key] = S
    return S


@kernel
def dryden_step(x, D, rng, noise_buf, y_out):
    """One step: write ``y_out[0:6] = C x`` (the current outputs), then ``x <- Ad x + Ld n``.

    Parameters
    ----------
    x : (8,) float64
        Filter state, advanced in place.
    D : DrydenDiscrete
        From :func:`discretize` (``Ad`` must be lower triangular, as it returns).
    rng : numpy.random.Generator
        Source of the ``len(noise_buf)`` standard normal draws of this step.
    noise_buf : (8,) float64
        Preallocated scratch of the noise dimension ``D.Ld.shape[1]``.
    y_out : (>= 6,) float64
        Receives (u, v, w [m/s], p, q, r [rad/s]) in the turbulence frame.

    Notes
    -----
    No allocation. Because ``Ad`` is lower triangular, updating rows from the last to the
    first reads only old values, so no second state buffer is needed.
    """
    Ad = D.Ad
    Ld = D.Ld
    C = D.C
    ns = x.shape[0]
    m = noise_buf.shape[0]
    for i in range(C.shape[0]):
        acc = 0.0
        for j in range(ns):
            acc += C[i, j] * x[j]
        y_out[i] = acc
    for k in range(m):
        noise_buf[k] = rng.standard_normal()
    for i in range(ns - 1, -1, -1):
        acc = 0.0
        for j in range(i + 1):
            acc += Ad[i, j] * x[j]
        for k in range(m):
            acc += Ld[i, k] * noise_buf[k]
        x[i] = acc


@kernel
def _run(x, D, rng, noise_buf, y):
    row = np.empty(6)
    for n in range(y.shape[0]):
        dryden_step(x, D, rng, noise_buf, row)
        for i in range(6):
            y[n, i] = row[i]


def simulate_dryden(spec: DrydenSpec, duration_s: float, dt_s: float,
                    rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Sample the turbulence on ``t = 0, dt, ..., duration`` from a stationary start.

    Equivalent to ``D = discretize(spec, dt_s)``, ``x = dryden_initial_state(D, rng)`` and
    one :func:`dryden_step` per sample (bit for bit).

    Parameters
    ----------
    spec : DrydenSpec
    duration_s : float
        Record length [s], >= dt_s.
    dt_s : float
        Step [s], > 0.
    rng : numpy.random.Generator

    Returns
    -------
    t : (N,) ndarray [s], N = floor(duration_s / dt_s) + 1
    y : (N, 6) ndarray, (u, v, w [m/s], p, q, r [rad/s]) in the turbulence frame
    """
    dt_s = _check_number("dt_s", dt_s, minimum=0.0, strict=True, unit="s")
    duration_s = _check_number("duration_s", duration_s, minimum=0.0, strict=True, unit="s")
    if duration_s < dt_s:
        raise ConfigError(f"wind: field 'duration_s' = {duration_s!r} is invalid: must be >= dt_s = {dt_s!r}",
                          field="duration_s", value=duration_s)
    n = int(math.floor(duration_s / dt_s + 1e-9)) + 1
    D = discretize(spec, dt_s)
    x = dryden_initial_state(D, rng)
    y = np.empty((n, 6))
    _run(x, D, rng, np.zeros(D.Ld.shape[1]), y)
    return np.arange(n) * dt_s, y


# ---------------------------------------------------------------------------------------
# Analytic spectra (from the spec formulas, independent of the state-space realisation)
# ---------------------------------------------------------------------------------------

def _transfer(spec: DrydenSpec, s: np.ndarray) -> np.ndarray:
    """H(s) of the six channels straight from the spec formulas, (6, len(s)) complex."""
    V, b = spec.airspeed_mps, spec.span_m
    Lu, Lv, Lw = spec.length_u_m, spec.length_v_m, spec.length_w_m
    su, sv, sw = spec.sigma_u_mps, spec.sigma_v_mps, spec.sigma_w_mps
    Hu = su * np.sqrt(2 * Lu / (np.pi * V)) / (1 + Lu / V * s)
    if spec.spec == "MIL-F-8785C":
        Hv = sv * np.sqrt(Lv / (np.pi * V)) * (1 + np.sqrt(3) * Lv / V * s) / (1 + Lv / V * s) ** 2
        Hw = sw * np.sqrt(Lw / (np.pi * V)) * (1 + np.sqrt(3) * Lw / V * s) / (1 + Lw / V * s) ** 2
        Hp = sw * np.sqrt(0.8 / V) * (np.pi / (4 * b)) ** (1 / 6) / (Lw ** (1 / 3) * (1 + 4 * b / (np.pi * V) * s))
    else:
        Hv = sv * np.sqrt(2 * Lv / (np.pi * V)) * (1 + 2 * np.sqrt(3) * Lv / V * s) / (1 + 2 * Lv / V * s) ** 2
        Hw = sw * np.sqrt(2 * Lw / (np.pi * V)) * (1 + 2 * np.sqrt(3) * Lw / V * s) / (1 + 2 * Lw / V * s) ** 2
        Hp = sw * np.sqrt(0.8 / V) * (np.pi / (4 * b)) ** (1 / 6) / ((2 * Lw) ** (1 / 3)
                                                                        * (1 + 4 * b / (np.pi * V) * s))
    Hq = S_Q * (s / V) / (1 + 4 * b / (np.pi * V) * s) * Hw
    Hr = S_R * (s / V) / (1 + 3 * b / (np.pi * V) * s) * Hv
    return np.vstack([Hu, Hv, Hw, Hp, Hq, Hr])


def dryden_psd(spec: DrydenSpec, omega_radps: np.ndarray) -> np.ndarray:
    """The spec spectra Phi(omega) = |H(j omega)|^2 of the six channels.

    Parameters
    ----------
    spec : DrydenSpec
    omega_radps : (n,) array_like
        Angular frequency [rad/s], >= 0.

    Returns
    -------
    (6, n) ndarray
        One-sided PSD in omega: [(m/s)^2 / (rad/s)] for u, v, w and [(rad/s)^2 / (rad/s)]
        for p, q, r, with ``integral_0^inf Phi d omega = variance``. The one-sided PSD in Hz
        (as ``scipy.signal.welch`` returns) is ``2 pi Phi(2 pi f)``.
    """
    w = np.atleast_1d(np.asarray(omega_radps, dtype=float))
    return np.abs(_transfer(spec, 1j * w)) ** 2


def dryden_variance(spec: DrydenSpec) -> np.ndarray:
    """Variance of the six channels from the spec spectra, (6,) [(m/s)^2, (rad/s)^2].

    u, v, w: sigma^2 (closed form). p: closed form
    ``0.1 pi^2 sigma_w^2 (pi/(4b))^(1/3) / (b L_w'^(2/3))`` (L_w' = L_w for MIL-F-8785C,
    2 L_w for MIL-HDBK-1797). q, r: numerical integral of Phi over [0, inf).
    Independent of the state-space realisation (used to check it).
    """
    b = spec.span_m
    lw_p = spec.length_w_m if spec.spec == "MIL-F-8785C" else 2.0 * spec.length_w_m
    var_p = 0.1 * math.pi ** 2 * spec.sigma_w_mps ** 2 * (math.pi / (4 * b)) ** (1 / 3) / (b * lw_p ** (2 / 3))
    out = [spec.sigma_u_mps ** 2, spec.sigma_v_mps ** 2, spec.sigma_w_mps ** 2, var_p]
    # integrate in x = ln(omega) over the band where the spectrum lives
    w_c = spec.airspeed_mps / min(spec.length_u_m, spec.length_v_m, spec.length_w_m, spec.span_m)
    for ch in (4, 5):
        f = lambda lx, ch=ch: float(dryden_psd(spec, [math.exp(lx)])[ch, 0]) * math.exp(lx)
        lo, hi = math.log(w_c) - 40.0, math.log(w_c) + 40.0
        val = 0.0
        edges = np.linspace(lo, hi, 41)
        for a, c in zip(edges[:-1], edges[1:]):
            val += integrate.quad(f, a, c, epsabs=0.0, epsrel=1e-12, limit=200)[0]
        out.append(val)
    return np.asarray(out)
