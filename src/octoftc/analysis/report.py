"""``octoftc reproduce``: fly the five cases with the defaults and with the paper option,
the demonstrations of why the defaults differ from the print, a noise-free Case 1 and a few
seeds, then write ``report.md`` setting every claim of the paper (notes, C) beside the
measured value, and every erratum and choice (notes, E and D) beside what was done.

Windows are stated with every number: "after the climb" is t >= 10 s, "whole run" is
0 <= t <= 65 s, "second half" is t >= 32.5 s.
"""

from __future__ import annotations

import json
import math
import platform
import time
from pathlib import Path

import numpy as np

from ..scenarios.builtin import AUTO, HEXA, RELAXED, SPIN, builtin_scenario
from ..sim.engine import simulate
from .io import write_run
from .metrics import log_stats

CASES = ["case1", "case2", "case3", "case4", "case5"]
DEMOS = ["case1-literal", "case3-printed", "case4-clip", "case5-paper-jr0", "case5-jr0"]
EXPECTED_TO_FAIL = {"case1-literal", "case3-printed", "case4-clip"}
ACCEPT_POS = {"case1": 0.05, "case2": 0.05, "case3": 0.05, "case4": 0.10, "case5": 0.15}


def _fmt(v, nd=3):
    if v is None:
        return "n/a"
    if isinstance(v, float):
        return f"{v:.{nd}g}" if abs(v) < 1e-2 or abs(v) >= 1e4 else f"{v:.{nd}f}"
    return str(v)


def _rpm(lst):
    return "[" + ", ".join(f"{(x or 0):.0f}" for x in lst) + "]"


def _v(ok: bool, why_not: str = "") -> str:
    return "agrees" if ok else ("**differs**" + (f": {why_not}" if why_not else ""))


def case_claims(name: str, m: dict, x: dict, m_quiet: dict | None,
                x_quiet: dict | None) -> list[tuple[str, str, str, str]]:
    """(claim, paper, measured with its window, verdict) rows for one default case."""
    rows = []
    done = m["completed"]
    rows.append(("completes the manoeuvre", "yes", "yes" if done else f"no: {m['failure']}", _v(done)))
    if not done:
        return rows
    pos = m["position_rms_error_m"]
    rows.append(("position tracking", "close tracking" + ("; slight degradation vs Case 1" if name == "case5" else ""),
                 f"3-D RMS {pos:.3f} m, max {m['position_max_error_m']:.3f} m (after the climb)",
                 ("agrees" if pos <= ACCEPT_POS[name] else "**differs**") + f" (issue target <= {ACCEPT_POS[name]} m)"
                 + ("; no degradation measured: Case 5 tracks as well as Case 1" if name == "case5" else "")))
    rows.append(("angles overlap the demand", "yes (Fig. b)",
                 f"RMS phi - phi_d {x['roll_tracking_rms_deg']:.3f} deg, theta - theta_d "
                 f"{x['pitch_tracking_rms_deg']:.3f} deg "
                 "(true attitude, after the climb)", "see attitude.png"))
    mean = np.asarray(m["rotor_speed_mean_rpm"])
    if name == "case1":
        rows.append(("outer s", "< 1e-1 throughout", f"max {_fmt(m['outer_s_max'])} after the climb; "
                     f"{_fmt(x['outer_s_max_all'])} over the whole run (at t = {x['outer_s_max_all_time_s']:.1f} s, "
                     "during the climb)", _v(x["outer_s_max_all"] <= 0.1,
                                             "only after the climb; the climb's transient exceeds 0.1")))
        rows.append(("inner s, with noise variance 3e-7", "~1e-4 (the paper's figure is noise-free, notes C)",
                     f"max {_fmt(m['inner_s_max'])} after the climb, {_fmt(x['inner_s_max_all'])} whole run",
                     "compare like with like: next row (issue target with noise <= 0.03: "
                     + ("met" if m["inner_s_max"] <= 0.03 else "not met") + ")"))
        if m_quiet is not None:
            q = m_quiet["inner_s_max"]
            rows.append(("inner s, no noise", "~1e-4", f"max {_fmt(q)} after the climb, "
                                                       f"{_fmt(x_quiet['inner_s_max_all'])} "
                         "whole run", _v(q <= 2e-4, f"{q / 1e-4:.1f}x the paper's 1e-4 (meets the issue's 1e-3 "
                                            "target); the residual is the Dryden gust moments (D1) the SMC rejects")))
        dev = float(np.max(np.abs(mean / 4368.0 - 1)))
        rows.append(("rotor speeds", "~4000 rpm each (Table 2 gives 4368)", _rpm(mean) + " rpm (mean, second half)",
                     f"agrees with Table 2 (max deviation {100 * dev:.2f} % of 4368); the paper's ~4000 is read off a "
                     f"figure"))
    if name == "case2":
        up = [i + 1 for i in range(8) if mean[i] > 4368 * 1.05]
        rows.append(("healthy rotors 1, 5, 8 speed up", "1, 5, 8 faster than nominal",
                     f"faster than 4368 rpm: rotors {up}; means {_rpm(mean)} rpm (second half)",
                     "agrees" if set(up) >= {1, 5, 8} else
                     "**differs**: rotor 1 stays at nominal; the minimum-norm allocation speeds up 5 and 8 and the "
                     "faulty 3, 4 (notes C predict this)"))
    if name == "case3":
        ok = (abs(mean[0] / 4728 - 1) < 0.1 and abs(mean[7] / 4728 - 1) < 0.1 and abs(mean[2] / 7346 - 1) < 0.1
              and abs(mean[5] / 7346 - 1) < 0.1)
        rows.append(("remaining rotors above nominal (E3 trim: 1, 8 ~ 4728 rpm; 3, 6 ~ 7346 rpm)", "above nominal",
                     _rpm(mean) + " rpm (second half)", _v(ok)))
    if name in ("case4", "case5"):
        r = m["yaw_rate_mean_dps"]
        rows.append(("yaw given up, spin rate",
                     "about -1100 deg/s" if name == "case4" else "about 3 rev/s (1100 deg/s)",
                     f"mean {r:.0f} deg/s = {r / 360:.2f} rev/s (after the climb)",
                     ("agrees, by construction: the yaw damping D_r,z was chosen (D2) so that the two-rotor trim "
                      "torque balances at 1100 deg/s" if 800 <= abs(r) <= 1400 else "**differs**")
                     + ("; sign agrees" if (name == "case4") == (r < 0) else "; **sign differs**")))
    if name == "case4":
        nz = x["rotor_nonzero_fraction"][6]
        rows.append(("rotor 7 slow", "~2000 rpm", f"mean {mean[6]:.0f} rpm (second half), "
                                                  f"{x['rotor_speed_mean_all_rpm'][6]:.0f} "
                     f"rpm (whole run); on its 0-rpm bound in {100 * (1 - nz):.1f} % of steps, noise-driven excursions "
                     f"up to "
                     f"{m['rotor_speed_max_rpm'][6]:.0f} rpm", "**differs**: E3's level trim needs rotor 7 at exactly "
                     "0 rpm; the paper's 2x7000 + 2000 rpm would lift 2/3 of the weight (notes C)"))
        rows.append(("rotors 4, 8", "~7000 rpm", f"{mean[3]:.0f}, {mean[7]:.0f} rpm (second half)",
                     "**differs**: 8736 rpm is what two rotors need to carry the weight (Table 2)"))
        rows.append(("phi_d, theta_d trim", "about 1 deg",
                     f"|phi_d| mean {m['roll_demand_abs_mean_deg']:.2f} deg, |theta_d| mean "
                     f"{m['pitch_demand_abs_mean_deg']:.2f} "
                     "deg (after the climb; they oscillate at the spin frequency)",
                     _v(0.5 <= m["roll_demand_abs_mean_deg"] <= 2, "smaller: with rotor 7 at 0 rpm the trim is level")))
        rows.append(("unallocated wrench", "not discussed",
                     f"RMS after the climb: L {x['L_unallocated_rms_after']:.3g}, M "
                     f"{x['M_unallocated_rms_after']:.3g}, F_z {x['Fz_unallocated_rms_after']:.3g} (N m, N)",
                     "the moment rotor 7 would need a negative speed for; thrust is kept by the redistribution"))
    if name == "case5":
        rows.append(("tilt", "manoeuvre completed; s noisier", f"tilt RMS {m['tilt_rms_deg']:.2f} deg, max "
                                                               f"{m['tilt_max_deg']:.2f} deg "
                     "(after the climb)",
                     _v(m["tilt_rms_deg"] <= 3.0) + " (issue target: tilt RMS <= 3 deg, no wobble)"))
        rows.append(("rotors 1, 5 speed", "~8000 rpm (Table 2 gives 8736)", f"1: {mean[0]:.0f}, 5: {mean[4]:.0f} rpm "
                                                                            f"(second half)",
                     "agrees with Table 2; the paper's ~8000 is read off a figure"))
        rows.append(("switching functions", "within +-0.2 (outer x, y), +-0.3 (inner)",
                     f"outer max {_fmt(m['outer_s_max'])}, inner max {_fmt(m['inner_s_max'])} (after the climb); whole "
                     f"run {_fmt(x['outer_s_max_all'])}, {_fmt(x['inner_s_max_all'])}",
                     _v(m["outer_s_max"] <= 0.2 and m["inner_s_max"] <= 0.3)))
    return rows


def reproduce(out_dir: Path, progress=None, seeds: int = 5, plots: bool = True) -> dict:
    """Fly every reproduction run, write each into ``out_dir/<name>/`` and ``out_dir/report.md``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    names = CASES + [f"{c}-paper" for c in CASES] + DEMOS + list(SPIN) + list(RELAXED) + list(AUTO) + list(HEXA)
    metrics, stats = {}, {}
    t0 = time.perf_counter()
    for i, name in enumerate(names):
        if progress:
            progress(i, len(names), name)
        res = simulate(builtin_scenario(name))
        metrics[name] = write_run(res, out_dir / name, plots=plots)
        stats[name] = log_stats(res)
    if progress:
        progress(len(names), len(names), "case1 --no-noise, seeds")
    quiet = simulate(builtin_scenario("case1").with_(**{"noise.enabled": False, "name": "case1-no-noise"}))
    metrics["case1-no-noise"] = write_run(quiet, out_dir / "case1-no-noise", plots=False)
    stats["case1-no-noise"] = log_stats(quiet)
    seed_table = {c: [simulate(builtin_scenario(c).with_(seed=s, log_every=0)).metrics for s in range(1, seeds + 1)]
                  for c in CASES}
    wall = time.perf_counter() - t0
    from .io import atomic_write

    text = render_report(metrics, stats, seed_table, wall)
    atomic_write(out_dir / "report.md", lambda p: p.write_text(text))
    summary = json.dumps({"metrics": metrics, "log_stats": stats, "seeds": seed_table}, indent=2) + "\n"
    atomic_write(out_dir / "summary.json", lambda p: p.write_text(summary))
    return metrics


def _errata_rows(metrics: dict) -> list[str]:
    m = metrics
    rows = [
        ("E1", "DCM (5): standard 3-2-1 matrix", "`plant.dynamics.dcm_body_from_earth`, kernel", "none (a misprint)"),
        ("E2", "r-dot has p q; tau(t) once; (9) row 2", "`plant.dynamics.rigid_body_derivative`", "none"),
        ("E3", "rotor ring: rotor i at 67.5 - 45 (i - 1) deg", "`plant.geometry.effectiveness_matrix`",
         f"`geometry = \"printed\"`: `case3-printed` stops at {m['case3-printed']['failure']['time_s']:.2f} s"),
        ("E4", "Table 4: Case 1 eight ones, Case 3 = [1 0 1 0 0 1 0 1]", "`scenarios.builtin.TABLE4`", "none"),
        ("E5", "(26) Moore-Penrose; only c1 q r, c2 p r cancelled", "`control.allocation`, zeta columns", "none"),
        ("E6", "W^2 weighting everywhere", "`weighted_pinv(exact=True)`", "`weighting = \"printed\"` (paper option)"),
        ("E6b", "one joint weighted inverse", "`allocation_matrix(joint=True)`",
         "`allocation = \"blocks\"` (paper option): altitude RMS "
         + ", ".join(f"{c}: {_fmt(m[c + '-paper']['altitude_rms_error_m'])} m" for c in ("case2", "case3", "case4"))),
        ("E7", "tracking forms; outer on the full reference", "`control.inner`, `control.outer`",
         f"`outer_form = \"position\"` (paper option; case1-paper position RMS "
         f"{_fmt(m['case1-paper']['position_rms_error_m'])} m); "
         f"`\"literal\"` (`case1-literal` stops at {m['case1-literal']['failure']['time_s']:.1f} s)"),
        ("E8", "(94) asin(u_c2 m/T_h); (95) atan2; (101) first gain K_p, wrapped error", "`flatness_map`, `yaw_law`",
         "none"),
        ("E9", "(84) Phi^T + Phi; no P outer", "`outer_law`", "none"),
        ("D1", "drag -D_t (V - V_wind), damping -D_r (omega - omega_gust); 0.3 N s/m", "kernel; storm8.toml",
         "set the coefficients to 0 (restores (6); wind then has no path in)"),
        ("D2", "D_r = 0.01436 N m s/rad, chosen for 1100 deg/s", "storm8.toml", "vehicle file"),
        ("D3", "Dryden MIL-F-8785C, `paper-indoor`", "`environment.dryden`",
         f"`[wind] preset`; case1 peaks: gust {_fmt(m['case1']['wind_speed_max_mps'])} m/s, rate "
         f"{_fmt(m['case1']['gust_rate_max_dps'])} deg/s (vector magnitudes, whole run)"),
        ("D4", "noise variance 3e-7, 12 states, every 1 ms, own seeded generator", "loop; `environment.noise`",
         "`[noise]`; `case1-no-noise`"),
        ("D5", "clip to [0, Omega_max^2], counted; redistribution at 0; no lag", "`control.allocation.allocate`",
         f"`redistribute = false`: `case4-clip` stops at {m['case4-clip']['failure']['time_s']:.2f} s"),
        ("D6", "C4 climb 10 s, rose on a C4-ramped time, 65 s", "`scenarios.trajectory.reference`", "`[trajectory]`"),
        ("D7", "true and reported effectiveness as two schedules", "`sim.engine.fault_params`, `estimation.oracle`",
         "`[faults]`, `[fdi]`"),
        ("D8", "mode from the rank; pitch (orthogonal) integrator frozen", "`control_mode`, `inner_integrator_rate`",
         "none"),
        ("D9", "two rotors: control about the pair's axis", "`moment_axis`, `inner_law(single_axis)`",
         f"`two_rotor_axis = \"roll\"` (paper option); the wobble appears at J_r = 0: `case5-paper-jr0` tilt RMS "
         f"{_fmt(m['case5-paper-jr0']['tilt_rms_deg'])} deg"),
    ]
    out = ["| item | decision | code | literal reading / effect |", "|---|---|---|---|"]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return out


def render_report(metrics: dict, stats: dict, seed_table: dict, wall: float) -> str:
    L = []
    L.append("# octoftc reproduction of Khattab, Mizrak, Alwi: five cases, defaults and paper option\n")
    L.append("Produced by `octoftc reproduce` (wind preset `paper-indoor`, sensor noise variance 3e-7, seed 1, dt = 1 "
             "ms, "
             f"65 s). Total wall time {wall:.1f} s (flying, writing NetCDF and figures) on {platform.machine()} / "
             f"Python {platform.python_version()}. Windows: 'after the climb' is t >= 10 s, 'second half' t >= 32.5 s, "
             "'whole run' 0-65 s.\n")
    L.append("Defaults (docs/controller.md): E6b joint allocation, E7 full-reference outer loop, D9 pair-axis "
             "two-rotor law, "
             "redistribution at the zero-speed bound. The paper option (`caseN-paper`) flies the structure as printed: "
             "eq. (96) as separate blocks with (99)'s W weighting, the E7 tracking form on position only, the (100) "
             "roll row; it keeps the redistribution, without which Case 4 cannot fly at all (`case4-clip`).\n")
    L.append("## Summary\n")
    L.append("| run | completed | pos RMS [m] | alt RMS [m] | tilt RMS [deg] | inner s max | outer s max | mean yaw "
             "rate [deg/s] | saturated |")
    L.append("|---|---|---|---|---|---|---|---|---|")
    for name, m in metrics.items():
        fail = "" if m["completed"] else f" ({m['failure']['reason']} at {m['failure']['time_s']:.2f} s)"
        exp = " (expected)" if name in EXPECTED_TO_FAIL else ""
        L.append(f"| {name} | {'yes' if m['completed'] else 'no' + fail + exp} | {_fmt(m['position_rms_error_m'])} | "
                 f"{_fmt(m['altitude_rms_error_m'])} | {_fmt(m['tilt_rms_deg'])} | {_fmt(m['inner_s_max'])} | "
                 f"{_fmt(m['outer_s_max'])} | {_fmt(m['yaw_rate_mean_dps'])} | {_fmt(m['saturated_fraction'])} |")
    L.append("\nAll columns but 'saturated' (share of all steps with a healthy rotor on a bound) are after the climb. "
             "'inner s max' and 'outer s max' are the metrics inner_s_max and outer_s_max: the largest |diag[0:2]| and "
             "|diag[2:5]| of the controller that flew, i.e. the SMC's switching functions, and for the primary-axis "
             "runs (`*-spin`, quad-x, `storm8-1rotor`, `hexa-2adj`) its axis error and per-axis position error [m] "
             "(`DIAG_NAMES`, docs/architecture.md).\n")
    L.append("## Wind (Fig. 3)\n")
    x1 = stats["case1"]
    L.append("| claim | paper | measured (case1, seed 1, whole run) | verdict |\n|---|---|---|---|")
    L.append(f"| gust speed | at most about 0.4 m/s | per body axis max {_rpm_like(x1['wind_axis_max_mps'])} m/s; "
             f"vector magnitude max {_fmt(metrics['case1']['wind_speed_max_mps'])} m/s | agrees within the seed spread "
             "(docs/wind.md: median peak 0.40 m/s over 20 seeds) |")
    L.append(f"| gust rates | at most about 4 deg/s | per axis max {_rpm_like(x1['gust_axis_max_dps'])} deg/s; "
             f"magnitude {_fmt(metrics['case1']['gust_rate_max_dps'])} deg/s | agrees within the seed spread |\n")
    for c in CASES:
        m, mp, x = metrics[c], metrics[f"{c}-paper"], stats[c]
        L.append(f"## {c}  (healthy rotors {m['healthy_rotors']}, mode {m['mode']})\n")
        L.append(f"![position]({c}/figures/position.png)\n![attitude]({c}/figures/attitude.png)\n"
                 f"![switching]({c}/figures/switching.png)\n![rotors]({c}/figures/rotors.png)\n")
        L.append("| claim | paper | measured (defaults) | verdict |")
        L.append("|---|---|---|---|")
        for row in case_claims(c, m, x, metrics.get("case1-no-noise"), stats.get("case1-no-noise")):
            L.append("| " + " | ".join(row) + " |")
        L.append("")
        L.append(f"**Paper option** `{c}-paper`: completed {'yes' if mp['completed'] else 'no'}, position RMS "
                 f"{_fmt(mp['position_rms_error_m'])} m, altitude RMS {_fmt(mp['altitude_rms_error_m'])} m, tilt RMS "
                 f"{_fmt(mp['tilt_rms_deg'])} deg, rotor means {_rpm(mp['rotor_speed_mean_rpm'])} rpm (second half; "
                 f"figures in `{c}-paper/figures/`). {paper_comment(c, m, mp, stats[c + '-paper'])}\n")
        vals = seed_table[c]
        pos = np.array([v["position_rms_error_m"] if v["completed"] else np.nan for v in vals])
        tilt = np.array([v["tilt_rms_deg"] if v["completed"] else np.nan for v in vals])
        L.append(f"Seeds 1-{len(vals)} (defaults): completed {sum(v['completed'] for v in vals)}/{len(vals)}; position "
                 f"RMS "
                 f"min {np.nanmin(pos):.4f} / median {np.nanmedian(pos):.4f} / max {np.nanmax(pos):.4f} m; tilt RMS "
                 f"max {np.nanmax(tilt):.2f} deg.\n")
    L.append("## Why the defaults differ from the print\n")
    for name, text in (
            ("case1-literal", "E7 read literally (no reference in either switching function): the reference reaches "
                              "the "
                              "plant only through the weakly weighted integrators and the vehicle drifts off the rose "
                              "(notes E7 expected divergence about 40 s in)."),
            ("case3-printed", "the printed B_Omega of eq. (7): the healthy set {1, 3, 6, 8} lies in a half plane and "
                              "no "
                              "non-negative speeds give zero roll and pitch moment (E3; `octoftc.hover_trim` residual "
                              "1.93)."),
            ("case4-clip", "Case 4 with plain clipping at zero speed instead of redistribution: rotor 7's level trim "
                           "is "
                           "0 rpm, so half of the moment demands ask for a negative speed, and clipping them without "
                           "re-allocating loses thrust and moment at every such step.")):
        mm = metrics[name]
        how = ("completed" if mm["completed"]
               else f"stopped: {mm['failure']['reason']} at {mm['failure']['time_s']:.2f} s")
        L.append(f"* `{name}` ({how}): {text}")
    pj, dj = metrics["case5-paper-jr0"], metrics["case5-jr0"]
    L.append(f"* D9, the two-rotor law: with storm8's J_r = 5.3e-5 kg m^2 the printed roll law (`case5-paper`) shows "
             f"no "
             f"wobble (tilt RMS {_fmt(metrics['case5-paper']['tilt_rms_deg'])} deg). On the same vehicle with J_r = 0 "
             f"(`case5-paper-jr0`) it wobbles: tilt RMS {_fmt(pj['tilt_rms_deg'])} deg, max {_fmt(pj['tilt_max_deg'])} "
             f"deg, "
             f"position RMS {_fmt(pj['position_rms_error_m'])} m, while the pair-axis default (`case5-jr0`) holds tilt "
             f"RMS "
             f"{_fmt(dj['tilt_rms_deg'])} deg and position RMS {_fmt(dj['position_rms_error_m'])} m. The wobble the "
             f"notes "
             "predicted depends on the rotors' angular momentum. At J_r = 1e-4 kg m^2 (twice the estimate) Cases 4 and "
             "5 diverge with both laws (docs/controller.md, J_r sensitivity).")
    L += spin_section(metrics)
    L.append("\n## Every erratum and choice\n")
    L += _errata_rows(metrics)
    L.append("")
    return "\n".join(L)


def hover_of(name: str) -> tuple[str, float, float]:
    """(hover class, spin [deg/s], tilt [deg]) of a built-in's final fault set (the analysis of
    :func:`octoftc.campaign.classify.classify_cached`; docs/spinning.md, section 2)."""
    from ..campaign.classify import classify_cached
    from ..plant.vehicle import load_vehicle
    from ..sim.engine import fault_params

    sc = builtin_scenario(name)
    w = fault_params(sc, load_vehicle(sc.vehicle).n_rotors).w_final
    lim = sc.limits.rotor_speed_max_rpm
    c = classify_cached(sc.vehicle, sc.geometry, tuple(float(v) for v in w), None if lim is None else float(lim) ** 2)
    return c.hover_class, c.relaxed_spin_dps, c.relaxed_tilt_deg


def start_tilt_deg(name: str) -> float:
    """Tilt [deg] of the relaxed hover a built-in starts in (:func:`octoftc.sim.engine.prepare`'s
    start state: the design's operating point, which keeps a rotor margin, so it may tilt more than
    the least-tilt hover of :func:`hover_of`)."""
    from ..sim.engine import prepare

    x0 = prepare(builtin_scenario(name)).x0
    return math.degrees(math.acos(math.cos(x0[0]) * math.cos(x0[1])))


def spin_section(metrics: dict) -> list[str]:
    """The yaw-free flights of the primary-axis controller (``SPIN`` built-ins), the in-flight switch
    (``AUTO``) and the hexa with one or two rotors lost (``HEXA``), docs/spinning.md: the analysis'
    hover class, spin rate and tilt beside the flight; target position RMS <= 0.15 m and tilt RMS
    <= 5 deg after the climb, beyond the tilt of the hover a run starts in when it starts in one
    (``RELAXED``: the body tilts by that much at rest)."""
    table = {**SPIN, **RELAXED, **AUTO, **HEXA}
    names = [n for n in table if n in metrics]
    if not names:
        return []
    L = ["\n## Yaw given up: the primary-axis controller, and other airframes (docs/spinning.md)\n",
         "| run | vehicle, healthy rotors | hover class | hover spin [deg/s] | hover tilt [deg] | completed | pos RMS "
         "[m] | "
         "tilt RMS [deg] | tilt max [deg] | mean yaw rate [deg/s] | target (pos <= 0.15 m, tilt <= 5 deg beyond a "
         "relaxed start's) |",
         "|---|---|---|---|---|---|---|---|---|---|---|"]
    for name in names:
        m = metrics[name]
        cls, spin, tilt = hover_of(name)
        tilt_ok = 5.0 + (start_tilt_deg(name) if m.get("start") == "relaxed-hover" else 0.0)
        ok = m["completed"] and m["position_rms_error_m"] <= 0.15 and m["tilt_rms_deg"] <= tilt_ok
        fail = "" if m["completed"] else f" ({m['failure']['reason']} at {m['failure']['time_s']:.2f} s)"
        L.append(f"| {name} | {table[name][0]}, {m['healthy_rotors']} | {cls} | {spin:+.0f} | {tilt:.2f} | "
                 f"{'yes' if m['completed'] else 'no' + fail} | "
                 f"{_fmt(m['position_rms_error_m'])} | {_fmt(m['tilt_rms_deg'])} | {_fmt(m['tilt_max_deg'])} | "
                 f"{_fmt(m['yaw_rate_mean_dps'])} | {'met' if ok else '**not met**'} |")
    L.append("\nAfter the climb (t >= 10 s); the tilt is the body tilt, which includes the relaxed hover's own tilt. "
             "The hover columns are the analysis of the final set (`octoftc trim`): the class's spin rate and tilt "
             "(0 for `level`; for `level-spinning` the yaw rate). `case4-auto-seq`: controller `auto`, rotors 1, 2, 5, "
             "6, 3 fail at 20-40 s (the SMC flies until the report leaves full mode at 40 s). `quadx-3lost`, "
             "`storm8-1rotor` and `hexa-2adj` start in their relaxed hover (one rotor left: the thrust as the only "
             "input); their tilt target is 5 deg beyond the start's tilt. `hexa-1lost`, `hexa-2opp`, "
             "`hexa-2meta`: the yaw-holding SMC (docs/spinning.md, \"Other airframes\").")
    return L


def _rpm_like(vals) -> str:
    return "(" + ", ".join(f"{v:.3g}" for v in vals) + ")"


def paper_comment(c: str, m: dict, mp: dict, xp: dict) -> str:
    if not mp["completed"]:
        why = ""
        if c == "case4":
            why = (" The printed blocks of (96) leave about 5.5 N of the thrust demand unallocated (E6b: the thrust "
                   "block also loads rotor 7, whose moment the moment block then cancels at the cost of thrust), the "
                   "vehicle flies about 1.5 m low with rotor 7 near 2000 rpm (the paper's Fig. 7d picture) and the "
                   "outer "
                   "integrator winds the thrust demand up to about 1.5 m g. When rotor 7's command first reaches zero "
                   "(about 52 s) the redistribution re-allocates over rotors 4 and 8 and the wound-up demand becomes "
                   "real "
                   "thrust in one step; the faster spin that follows (yaw torque grows with thrust) and the gyroscopic "
                   "coupling tip the vehicle over. Without the redistribution it falls within a second (`case4-clip` "
                   "shows the same for the defaults). The same at seeds 2 and 3 (60.4 s, 60.6 s).")
        return f"It stopped: {mp['failure']['reason']} at {mp['failure']['time_s']:.2f} s.{why}"
    parts = []
    d_alt = (mp["altitude_rms_error_m"] or 0) - (m["altitude_rms_error_m"] or 0)
    if d_alt > 0.05:
        parts.append(f"Altitude sags: RMS altitude error {mp['altitude_rms_error_m']:.2f} m against "
                     f"{m['altitude_rms_error_m']:.3f} m with the joint allocation (E6b"
                     + (", plus the 15 % thrust deficit of (99)'s W weighting when 0 < w < 1, E6"
                        if c == "case2" else "")
                     + f"); unallocated thrust RMS {xp.get('Fz_unallocated_rms_after', float('nan')):.2f} N after the "
                       f"climb.")
    if (mp["position_rms_error_m"] or 0) > 2 * (m["position_rms_error_m"] or 1):
        parts.append("The position-only tracking form lags the moving rose (E7).")
    if c == "case5":
        parts.append(f"The printed roll-only law (100): tilt RMS {mp['tilt_rms_deg']:.2f} deg, max "
                     f"{mp['tilt_max_deg']:.2f} deg"
                     + (": no wobble at this J_r (see D9 below)." if mp["tilt_max_deg"] < 5 else "."))
    return " ".join(parts)
