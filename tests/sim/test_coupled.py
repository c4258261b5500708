"""The coupled loop's Floquet analysis (octoftc.sim.coupled) and the position-loop scale it picks
(controller.position_scale = "auto"): the prediction matches the flight, and sets whose loop is
stable at the default gains keep them."""

import numpy as np
import pytest

from octoftc.scenarios.builtin import builtin_scenario
from octoftc.scenarios.schema import parse_scenario
from octoftc.sim.coupled import POSITION_SCALES, analysis_scenario, coupled_stability
from octoftc.sim.engine import Simulator, prepare, simulate

HEXA_12 = [1.0, 1, 0, 0, 0, 0]  # hexa, rotors 1 and 2 left: relaxed hover at 37.1 deg


def _hexa_hold(**controller):
    return parse_scenario({
        "name": "hexa-12", "vehicle": "hexa", "faults": {"effectiveness": HEXA_12, "onset_s": 0.0},
        "controller": {"kind": "primary-axis", **controller}, "modes": {"select": "trim"},
        "initial": {"state": "relaxed-hover"}, "duration_s": 20.0, "log_every": 0,
        "trajectory": {"amplitude_m": 0.0, "climb_s": 0.0, "z_des_m": 0.0, "ramp_s": 0.0}})


def test_floquet_growth_rate_predicts_whether_the_hover_holds():
    """hexa {1, 2}: at the default position gains the coupled loop grows (+2.8 1/s) and the hold
    tips over within 3 s even in still air; at a quarter of the loop's speed it decays and holds.
    The relative equilibrium is a fixed point of the turned-back map to round-off."""
    sc = _hexa_hold()
    fast = coupled_stability(analysis_scenario(sc, HEXA_12, 1.0), simulator=Simulator)
    slow = coupled_stability(analysis_scenario(sc, HEXA_12, 0.25), simulator=Simulator)
    assert fast.growth_rate > 1.0 and slow.growth_rate < 0.0
    assert fast.residual < 1e-9 and slow.residual < 1e-9 and not fast.diverged
    # the multiplier of psi (the symmetry) is left out: none sits at 1 for the stable loop
    assert np.max(np.abs(slow.multipliers)) < 1.0
    still = {"wind": {"enabled": False}, "noise": {"enabled": False}}
    bad = simulate(sc.with_(**{"controller.position_scale": 1.0, **still}))
    good = simulate(sc.with_(**{"controller.position_scale": 0.25, **still}))
    assert not bad.completed and bad.failure["time_s"] < 3.0
    assert good.completed and good.metrics["position_max_error_m"] < 0.05


def test_auto_position_scale_picks_the_first_stable_scale_and_records_it():
    """'auto' resolves to the first scale of the ladder whose loop is stable (hexa {1, 2}: 0.25):
    for a design named before the flight the resolved scenario carries the number; for the in-flight
    design of the reported set the design table's entry does (and the run's reconfigurations), and
    the hold completes in gusts and noise."""
    from octoftc.sim.design_table import set_index

    sc = _hexa_hold()
    named = prepare(sc.with_(**{"controller.effectiveness": HEXA_12}))
    assert named.scenario.controller.position_scale == 0.25
    sim = Simulator(sc)
    assert sim.scenario.controller.position_scale == "auto"  # chosen per reported set, in flight
    sim.advance(1)
    s = sim.reconfigurations[0]["design"]["position_scale"]
    assert s == 0.25 and s in POSITION_SCALES
    for bigger in POSITION_SCALES[:POSITION_SCALES.index(s)]:
        assert coupled_stability(analysis_scenario(sc, HEXA_12, bigger), simulator=Simulator).growth_rate > 0.0
    j = set_index(HEXA_12)
    cp = sim.prepared.cp
    assert cp.kp[j] == pytest.approx(4.0 * s ** 2) and cp.kd[j] == pytest.approx(3.6 * s)
    res = simulate(sc)
    assert res.completed and res.extra["reconfigurations"][0]["design"]["position_scale"] == s


@pytest.mark.parametrize("name", ["case5-spin", "case4-spin", "quadx-1lost"])
def test_a_loop_stable_at_the_default_gains_keeps_them(name):
    """The sets whose coupled loop is stable at scale 1 fly exactly as with position_scale = 1."""
    sc = builtin_scenario(name).with_(duration_s=12.0)
    ra = simulate(sc)
    assert [e["design"]["position_scale"] for e in ra.extra["reconfigurations"]] == [1.0]
    a = ra.metrics
    b = simulate(sc.with_(**{"controller.position_scale": 1.0})).metrics
    for k in ("position_rms_error_m", "tilt_rms_deg", "rotor_speed_max_rpm"):
        assert a[k] == b[k]
