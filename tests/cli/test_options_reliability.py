"""Issue 25: the defects that tests/cli/test_options_hypothesis.py found in the options of
trim, compare and animate, each pinned by a regression test that failed before its fix."""

from __future__ import annotations

import time

import pytest

from octoftc.cli import main


def test_trim_names_a_bad_geometry(capsys):
    """`trim --geometry Ring` said "geometry variant 'Ring' is not known", naming no option."""
    assert main(["trim", "--healthy", "11111100", "--geometry", "Ring"]) == 2
    cap = capsys.readouterr()
    assert "invalid trim option --geometry = 'Ring'" in cap.err and "ring, printed" in cap.err and cap.out == ""
    assert main(["trim", "--healthy", "11111100", "--geometry", "printed"]) == 0
    capsys.readouterr()
    # the printed matrix exists for the storm8 only: named too (was "exists only for 8 rotors")
    assert main(["trim", "--healthy", "1111", "--vehicle", "quad-x", "--geometry", "printed"]) == 2
    assert "invalid trim option --geometry = 'printed'" in capsys.readouterr().err


@pytest.mark.parametrize("rpm", ["1e-300", "1e-200", "0.5"])
def test_a_tiny_rotor_speed_limit_is_refused_everywhere(rpm, tmp_path, capsys):
    """A limit of 1e-300 rpm squared to 0 rpm^2: `trim` exited 2 with "u_max must be > 0 rpm^2",
    naming no option; the vehicle file, the scenario, sweep and the Gym accepted it. The
    smallest limit is now 1 rpm (octoftc.plant.vehicle.ROTOR_SPEED_MIN_RPM), everywhere."""
    from octoftc.envs.env import OctoEnv
    from octoftc.errors import ConfigError
    from octoftc.plant.vehicle import ROTOR_SPEED_MIN_RPM

    assert ROTOR_SPEED_MIN_RPM == 1.0
    assert main(["trim", "--healthy", "11111100", "--rotor-speed-max", rpm]) == 2
    assert "invalid trim option --rotor-speed-max" in capsys.readouterr().err
    assert main(["sweep", "--healthy", "11111111", "--rotor-speed-max", rpm, "--out", str(tmp_path / "w"),
                 "--quiet"]) == 2
    assert "--rotor-speed-max" in capsys.readouterr().err and not (tmp_path / "w").exists()
    f = tmp_path / "s.toml"
    f.write_text(f'name = "s"\nduration_s = 0.05\n[limits]\nrotor_speed_max_rpm = {float(rpm)!r}\n')
    assert main(["run", str(f), "--out", str(tmp_path / "o"), "--no-plots"]) == 2
    assert "rotor_speed_max_rpm" in capsys.readouterr().err and not (tmp_path / "o").exists()
    with pytest.raises(ConfigError) as e:
        OctoEnv("hover", omega_max_rpm=float(rpm))
    assert e.value.field == "omega_max_rpm"
    # 1 rpm is the limit itself: accepted (a vehicle that cannot hover, class none)
    assert main(["trim", "--healthy", "11111100", "--rotor-speed-max", "1"]) == 0
    assert "class none" in capsys.readouterr().out


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("anim") / "run"
    assert main(["run", "case1", "--out", str(d), "--duration", "0.1", "--no-plots"]) == 0
    return d


@pytest.mark.parametrize("speed", ["1e-300", "1e-308", "1e-6"])
def test_animate_refuses_a_video_of_too_many_frames(run_dir, tmp_path, speed, capsys):
    """`animate --speed 1e-300` was a raw numpy "Maximum allowed size exceeded" (exit 1) and
    1e-308 an OverflowError; `--speed 1e-6` of a 0.1 s log asked for 10^5 frames of MP4 (about
    an hour of rendering; a 65 s run: days). The frame count is bounded before anything is
    allocated or written (octoftc.analysis.animate.MP4_MAX_FRAMES)."""
    from octoftc.analysis.animate import MP4_MAX_FRAMES

    out = tmp_path / "v.mp4"
    t0 = time.perf_counter()
    assert main(["animate", str(run_dir), "--out", str(out), "--speed", speed, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "invalid animate option --speed" in err and str(MP4_MAX_FRAMES) in err
    assert not out.exists() and list(tmp_path.iterdir()) == [] and time.perf_counter() - t0 < 5


def test_animate_at_the_frame_cap_is_not_refused(run_dir, monkeypatch, tmp_path):
    """The cap counts the frames drawn: a window of exactly the cap renders."""
    from octoftc.analysis import animate as A

    monkeypatch.setattr(A, "MP4_MAX_FRAMES", 4)  # 0.1 s at 30 frames/s: 3 frames + the last sample
    out = tmp_path / "v.mp4"
    assert main(["animate", str(run_dir), "--out", str(out), "--quiet"]) == 0 and out.stat().st_size > 0
    monkeypatch.setattr(A, "MP4_MAX_FRAMES", 3)
    assert main(["animate", str(run_dir), "--out", str(tmp_path / "w.mp4"), "--quiet"]) == 2


def test_compare_of_two_onsets_without_a_measured_rms_writes_its_report(tmp_path, capsys):
    """`compare --onset 0,0.01 --duration 0.03` (runs shorter than the climb: no RMS) flew every
    run, then raised in the onset figure ("Data cannot be log-scaled", exit 1), leaving the
    folder without report.md."""
    from unittest import mock

    from octoftc.campaign.executors import InlineExecutor

    out = tmp_path / "c"
    with mock.patch("octoftc.campaign.executors.make_executor", lambda *a, **k: InlineExecutor()):
        rc = main(["compare", "--out", str(out), "--healthy", "case4", "--controllers", "smc", "--onset", "0,0.01",
                   "--duration", "0.03", "--quiet"])
    assert rc == 0, capsys.readouterr().err
    assert (out / "report.md").is_file() and (out / "figures" / "compare_onset.png").stat().st_size > 0
    assert "Faults in flight against faults from the start" in (out / "report.md").read_text()
