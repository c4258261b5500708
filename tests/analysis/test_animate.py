"""Flight animation: frames from plain arrays, run folders to MP4/GIF, the CLI."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from octoftc import load_vehicle  # noqa: E402
from octoftc.analysis import animate as A  # noqa: E402

VEH = load_vehicle("storm8")
N = VEH.n_rotors
HOVER = VEH.hover_speed_rpm


def _state(phi=0.0, theta=0.0, psi=0.0, pos=(0.0, 0.0, -10.0)):
    x = np.zeros(12)
    x[0:3] = phi, theta, psi
    x[9:12] = pos
    return x


def _count(frame, rgb, tol=40):
    d = np.abs(frame.astype(int) - np.array(rgb)[None, None, :]).sum(axis=2)
    return int((d < tol).sum())


RED = (0xD6, 0x27, 0x28)
GREEN = (0x2C, 0xA0, 0x2C)


def test_body_to_earth_is_the_transpose_of_the_plant_dcm():
    from octoftc.plant.dynamics import dcm_body_from_earth

    rng = np.random.default_rng(3)
    for _ in range(5):
        phi, theta, psi = rng.uniform(-1.2, 1.2, 3)
        R = np.zeros((3, 3))
        dcm_body_from_earth(phi, theta, psi, R)
        np.testing.assert_allclose(A.body_to_earth(phi, theta, psi), R.T, atol=1e-14)
    # yaw 90 deg: body x points east
    np.testing.assert_allclose(A.body_to_earth(0, 0, math.pi / 2) @ [1, 0, 0], [0, 1, 0], atol=1e-15)


def test_render_frame_shape_and_marks():
    ren = A.FlightRenderer(VEH, speed_max_rpm=1.3 * HOVER, follow=True)
    w = np.ones(N)
    speeds = np.full(N, HOVER)
    f_ok = ren.render(_state(), speeds, w, t=1.0, mode=0, fdi=w)
    assert f_ok.shape == (480, 640, 3) and f_ok.dtype == np.uint8
    w_fail = w.copy()
    w_fail[[1, 2]] = 0.0
    sp_fail = speeds.copy()
    sp_fail[[1, 2]] = 0.0
    f_fail = ren.render(_state(), sp_fail, w_fail, t=1.0, mode=0, fdi=w_fail)
    # failed rotors are marked in red; none is red when all are healthy
    assert _count(f_ok, RED) < 5 < _count(f_fail, RED)
    # thrust arrows (green) only where rotors turn
    f_still = ren.render(_state(), np.zeros(N), w, t=1.0)
    assert _count(f_still, GREEN) < 5 < _count(f_ok, GREEN)
    # the disc shading follows the speed
    f_slow = ren.render(_state(), 0.3 * speeds, w, t=1.0, mode=0, fdi=w)
    assert np.abs(f_slow.astype(int) - f_ok.astype(int)).sum() > 0
    with pytest.raises(A.ShapeError):
        ren.render(np.zeros(11), speeds, w)
    with pytest.raises(A.ShapeError):
        ren.render(_state(), speeds[:3], w)


def test_render_frame_plain_arrays_reuses_one_figure(monkeypatch):
    geo = A.RotorGeometry.from_vehicle(VEH)
    a = A.render_frame(_state(), np.full(N, HOVER), np.ones(N), geo, size=(320, 240))
    assert a.shape == (240, 320, 3)
    ren = next(r for k, r in A._RENDERERS.items() if k[0] == geo and k[1] == (320, 240))
    calls = []
    orig = ren.canvas.draw
    monkeypatch.setattr(ren.canvas, "draw", lambda *a, **k: (calls.append(1), orig(*a, **k)))
    axes_before, discs = list(ren.fig.axes), ren.discs
    for k in range(6):  # small moves inside the follow box: blitting only, no full redraw
        b = A.render_frame(_state(pos=(0.01 * k, 0.0, -10.0), psi=0.3 * k), np.full(N, HOVER), np.ones(N), geo,
                           size=(320, 240))
    assert len(calls) == 0
    assert ren.fig.axes == axes_before and ren.discs is discs
    assert np.abs(a.astype(int) - b.astype(int)).sum() > 0  # the yaw shows
    # a move out of the box re-centres it: one full redraw
    A.render_frame(_state(pos=(5.0, 0.0, -10.0)), np.full(N, HOVER), np.ones(N), geo, size=(320, 240))
    assert len(calls) == 1


def test_frame_indices():
    t = np.arange(0, 10.0, 0.001)
    idx = A.frame_indices(t, fps=30, speed=1.0, t_from=2.0, t_to=4.0)
    assert len(idx) == 61 and t[idx[0]] == pytest.approx(2.0) and t[idx[-1]] == pytest.approx(4.0)
    assert np.all(np.diff(idx) > 0)
    idx2 = A.frame_indices(t, fps=30, speed=2.0, t_from=2.0, t_to=4.0)
    assert len(idx2) == 31
    np.testing.assert_allclose(np.diff(t[idx2]), 2.0 / 30, atol=1.1e-3)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    from octoftc.analysis.io import write_run
    from octoftc.scenarios.builtin import builtin_scenario
    from octoftc.sim.engine import simulate

    sc = builtin_scenario("case2").with_(duration_s=1.5, **{"faults.onset_s": 0.5, "fdi.delay_s": 0.2})
    d = tmp_path_factory.mktemp("run")
    write_run(simulate(sc), d, plots=False)
    return d


def test_load_run_fdi_from_scenario_and_from_channels(run_dir, tmp_path):
    import shutil

    import xarray as xr

    run = A.load_run(run_dir)
    w = np.asarray(run.scenario.faults.effectiveness)
    assert run.fdi_source == "fdi_w channels"  # the loop logs the report
    before, between, after = run.t < 0.5, (run.t >= 0.5) & (run.t < 0.7), run.t >= 0.7
    assert np.all(run.w_true[before] == 1.0) and np.all(run.w_true[between | after] == w)
    assert np.all(run.w_fdi[before | between] == 1.0) and np.all(run.w_fdi[after] == w)
    # without the fdi_w1..n channels (an older run) the report is rebuilt from the scenario
    d2 = tmp_path / "without_fdi"
    shutil.copytree(run_dir, d2)
    with xr.open_dataset(d2 / "timeseries.nc", engine="h5netcdf") as ds:
        ds = ds.load()
    ds = ds.drop_vars([f"fdi_w{i + 1}" for i in range(N)])
    (d2 / "timeseries.nc").unlink()
    ds.to_netcdf(d2 / "timeseries.nc", engine="h5netcdf")
    run2 = A.load_run(d2)
    assert run2.fdi_source.startswith("scenario")
    np.testing.assert_array_equal(run2.w_fdi, run.w_fdi)


@pytest.mark.parametrize("suffix", ["gif", "mp4"])
def test_animate_run_writes_every_frame(run_dir, tmp_path, suffix):
    out = tmp_path / f"flight.{suffix}"
    seen = []
    path = A.animate_run(run_dir, out, fps=10, speed=1.0, t_from=0.2, t_to=1.2, progress=lambda d, n: seen.append(
        (d, n)))
    expected = 11
    assert path == out and out.stat().st_size > 1000
    assert seen[-1] == (expected, expected) and len(seen) == expected
    if suffix == "gif":
        from PIL import Image

        im = Image.open(out)
        assert im.n_frames == expected and im.size == (640, 480)
        assert im.info["duration"] == 100
        im.seek(expected - 1)  # t = 1.2 s, after the onset: failed rotors red, thrust arrows green
        last = np.asarray(im.convert("RGB"))
        assert _count(last, RED) > 5 and _count(last, GREEN) > 5
        im.seek(0)  # t = 0.2 s, before the onset: nothing failed
        assert _count(np.asarray(im.convert("RGB")), RED) < 5
    else:
        import imageio_ffmpeg

        gen = imageio_ffmpeg.read_frames(str(out))
        meta = next(gen)
        assert meta["size"] == (640, 480) and meta["fps"] == 10
        assert sum(1 for _ in gen) == expected


def test_animate_cli_bad_options_name_the_option(run_dir, tmp_path, capsys):
    from octoftc.cli import main

    cases = [(["--fps", "0"], "--fps"), (["--out", str(tmp_path / "x.avi")], "--out"), (["--speed", "-1"], "--speed"),
             (["--from", "1.0", "--to", "0.5"], "--to"), (["--from", "99"], "--from")]
    for args, opt in cases:
        assert main(["animate", str(run_dir), *args, "--quiet"]) == 2
        err = capsys.readouterr().err
        assert opt in err, (args, err)
    assert main(["animate", str(tmp_path / "nothing"), "--quiet"]) == 2
    assert "RUN_DIR" in capsys.readouterr().err
    out = tmp_path / "c.gif"
    assert main(["animate", str(run_dir), "--out", str(out), "--fps", "5", "--from", "1", "--follow", "--quiet"]) == 0
    assert out.is_file()
