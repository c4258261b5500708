"""Issue 25: ``octoftc trim`` options (items 11, 16, 17, 18, 33)."""

from __future__ import annotations

import time

import pytest

from octoftc.cli import main

V16 = """name = "v16"
mass_kg = 2.0
inertia_kgm2 = [0.02, 0.02, 0.04]
thrust_coeff_N_per_rpm2 = 7.8e-8
torque_coeff_Nm_per_rpm2 = 1.8e-9
arm_m = 0.3
rotor_inertia_kgm2 = 5e-5
[ring]
count = 16
first_azimuth_deg = 0.0
step_deg = 22.5
first_spin = 1
"""


def _trim(args, capsys):
    rc = main(["trim", *args])
    out = capsys.readouterr()
    assert "Traceback" not in out.err
    return rc, out.out + out.err


@pytest.mark.parametrize("args, words", [
    (["--healthy", "case5", "--vehicle", "quad-x"], "8-rotor storm8"),  # item 18: ShapeError, exit 1
    (["--healthy", "cases", "--vehicle", "hexa"], "8-rotor storm8"),
    (["--healthy", "101"], "invalid trim option --healthy"),  # item 33: said "invalid sweep option"
    (["--healthy", "10001000", "--effectiveness", "0.5,0.5"], "more than once"),  # item 16
    (["--healthy", "10001000", "--effectiveness", "1e-300"], "--effectiveness"),
    (["--healthy", "10001000", "--rotor-speed-max", "1e154"], "--rotor-speed-max"),  # item 11
])
def test_bad_trim_options_exit_2_naming_the_option(capsys, args, words):
    rc, text = _trim(args, capsys)
    assert rc == 2 and words in text and "sweep option" not in text, text


def test_all_sets_of_a_16_rotor_vehicle_are_refused_at_once(tmp_path, capsys):
    """Item 17: trim --healthy all on a 16-rotor vehicle ran for hours with no output."""
    f = tmp_path / "v16.toml"
    f.write_text(V16)
    t0 = time.perf_counter()
    rc, text = _trim(["--healthy", "all", "--vehicle", str(f)], capsys)
    assert rc == 2 and "65535" in text and "--healthy" in text and time.perf_counter() - t0 < 10
    rc, text = _trim(["--healthy", "1" * 16, "--vehicle", str(f)], capsys)
    assert rc == 0 and "class level" in text


def test_rotor_speed_limit_overflow_is_refused_everywhere(tmp_path, capsys):
    """Item 11: a limit of 1e154 rpm or more overflowed float ** 2 (run, vehicle file)."""
    f = tmp_path / "s.toml"
    f.write_text('name = "s"\nduration_s = 0.05\n[limits]\nrotor_speed_max_rpm = 1e154\n')
    assert main(["run", str(f), "--out", str(tmp_path / "o"), "--no-plots"]) == 2
    assert "rotor_speed_max_rpm" in capsys.readouterr().err
    v = tmp_path / "v.toml"
    v.write_text(V16.replace('arm_m = 0.3\n', 'arm_m = 0.3\nrotor_speed_max_rpm = 1e200\n'))
    assert main(["trim", "--healthy", "1" * 16, "--vehicle", str(v)]) == 2
    assert "rotor_speed_max_rpm" in capsys.readouterr().err
    assert main(["sweep", "--healthy", "11111111", "--rotor-speed-max", "1e154", "--out", str(tmp_path / "w"),
                 "--quiet"]) == 2
    assert "--rotor-speed-max" in capsys.readouterr().err and not (tmp_path / "w").exists()
