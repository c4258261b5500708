"""Issue 25: animate on damaged, diverged and tiny run folders, unwritable and interrupted outputs."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("imageio_ffmpeg")

from octoftc.analysis import animate as A  # noqa: E402
from octoftc.cli import main  # noqa: E402
from octoftc.errors import ConfigError  # noqa: E402


@pytest.fixture(scope="module")
def diverged(tmp_path_factory):
    """A run stopped by the tilt bound at t = 0.955 s (955 log rows of 1 ms)."""
    from octoftc.analysis.io import write_run
    from octoftc.scenarios.builtin import builtin_scenario
    from octoftc.sim.engine import simulate

    res = simulate(builtin_scenario("case2").with_(duration_s=1.5, **{"limits.tilt_max_deg": 1.0}))
    assert not res.completed
    d = tmp_path_factory.mktemp("div")
    write_run(res, d, plots=False)
    return d


def _edit_series(src: Path, dst: Path, edit) -> Path:
    import xarray as xr

    shutil.copytree(src, dst)
    with xr.open_dataset(dst / "timeseries.nc", engine="h5netcdf") as ds:
        ds = edit(ds.load())
    (dst / "timeseries.nc").unlink()
    ds.to_netcdf(dst / "timeseries.nc", engine="h5netcdf")
    return dst


def _frames(monkeypatch):
    """Capture every rendered frame's (t, state, text)."""
    seen = []
    real = A.FlightRenderer.render

    def render(self, state, *a, **kw):
        seen.append((kw.get("t"), np.array(state), kw.get("text", "")))
        return real(self, state, *a, **kw)

    monkeypatch.setattr(A.FlightRenderer, "render", render)
    return seen


def test_the_failure_frame_is_always_the_last(diverged, tmp_path, monkeypatch):
    """Item 29: the animation of a diverged run dropped its final sample and never said why it stopped."""
    seen = _frames(monkeypatch)
    A.animate_run(diverged, tmp_path / "f.gif", fps=7)  # 7 fps: the frame grid misses t = 0.955 s
    run = A.load_run(diverged)
    assert seen[-1][0] == pytest.approx(run.t[-1]) and "STOPPED: tilt" in seen[-1][2]
    assert not any("STOPPED" in s[2] for s in seen[:-1])


def test_truncated_or_non_finite_series(diverged, tmp_path, monkeypatch):
    """Item 20: a truncated timeseries.nc was a traceback; a log ending non-finite gave NaN axis limits."""
    bad = tmp_path / "trunc"
    shutil.copytree(diverged, bad)
    data = (bad / "timeseries.nc").read_bytes()
    (bad / "timeseries.nc").write_bytes(data[: len(data) // 2])
    with pytest.raises(ConfigError) as e:
        A.animate_run(bad, tmp_path / "x.gif")
    assert e.value.field == "RUN_DIR" and "timeseries.nc" in str(e.value)
    assert main(["animate", str(bad), "--out", str(tmp_path / "x.gif"), "--quiet"]) == 2

    def nan_tail(ds):
        for v in ("phi", "x_e", "z_e"):
            ds[v][-20:] = np.nan
        return ds

    nf = _edit_series(diverged, tmp_path / "nan", nan_tail)
    seen = _frames(monkeypatch)
    A.animate_run(nf, tmp_path / "n.gif", fps=5)
    assert all(np.isfinite(s[1]).all() for s in seen) and "STOPPED" in seen[-1][2]


def test_one_sample_log_names_the_run_not_from(diverged, tmp_path, capsys):
    """Item 30: a one-sample log blamed '--from = None'."""
    one = _edit_series(diverged, tmp_path / "one", lambda ds: ds.isel(time=slice(0, 1)))
    assert main(["animate", str(one), "--out", str(tmp_path / "o.gif"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "RUN_DIR" in err and "at least two" in err and "--from" not in err


def test_unwritable_out_is_exit_4_before_rendering(diverged, tmp_path, capsys, monkeypatch):
    """Item 21: an unwritable --out gave a traceback after all the work."""
    seen = _frames(monkeypatch)
    f = tmp_path / "file"
    f.write_text("x")
    (tmp_path / "d.gif").mkdir()
    for out in (f / "x.gif", tmp_path / "d.gif", Path("/proc/octoftc/x.gif")):
        assert main(["animate", str(diverged), "--out", str(out), "--quiet"]) == 4
        assert str(out) in capsys.readouterr().err
    assert seen == []


def test_interrupted_mp4_keeps_the_previous_video(diverged, tmp_path, capsys, monkeypatch):
    """Item 25: an interrupted MP4 replaced the previous video with a truncated one, silently."""
    out = tmp_path / "flight.mp4"
    assert main(["animate", str(diverged), "--out", str(out), "--fps", "5", "--quiet"]) == 0
    before = out.read_bytes()
    real = A.FlightRenderer.render
    n = [0]

    def render(self, *a, **kw):
        n[0] += 1
        if n[0] > 3:
            raise KeyboardInterrupt
        return real(self, *a, **kw)

    monkeypatch.setattr(A.FlightRenderer, "render", render)
    assert main(["animate", str(diverged), "--out", str(out), "--fps", "30", "--quiet"]) == 130
    assert "interrupted" in capsys.readouterr().err
    assert out.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["flight.mp4"]
