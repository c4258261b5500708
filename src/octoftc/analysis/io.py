"""Writing a run to disk: metrics.json, the time series (NetCDF-4 with units), scenario.toml.

NetCDF-4 (HDF5) is self-describing and opens in xarray/pandas
(``xarray.open_dataset("timeseries.nc")``) and in MATLAB (``ncread``/``ncinfo``).
"""

from __future__ import annotations

import json
from pathlib import Path

from ..scenarios.schema import scenario_to_toml


def to_dataset(res):
    """The logged channels of a SimResult as an ``xarray.Dataset`` indexed by time [s]."""
    import xarray as xr

    t = res.log[:, 0]
    data_vars = {}
    for j, (name, unit) in enumerate(res.channels):
        if name == "t":
            continue
        attrs = {"units": unit}
        if name == "mode":
            attrs.update({"flag_values": [0, 1, 2, 3], "flag_meanings": "full no_yaw roll_only none"})
        if name in ("psi", "psi_meas"):
            attrs["comment"] = "not wrapped: the vehicle may spin many turns"
        data_vars[name] = ("time", res.log[:, j], attrs)
    ds = xr.Dataset(data_vars, coords={"time": ("time", t, {"units": "s", "long_name": "simulation time"})})
    ds.attrs.update({"scenario": res.scenario.name, "seed": int(res.scenario.seed),
                     "completed": int(res.completed), "conventions": "octoftc time series; NED frame, z down",
                     "failure": json.dumps(res.failure), "source": "octoftc"})
    return ds


def write_run(res, out_dir: Path, plots: bool = True) -> dict:
    """Write metrics.json, timeseries.nc, scenario.toml (and figures/) for one run into ``out_dir``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    m = res.metrics
    (out_dir / "metrics.json").write_text(json.dumps(m, indent=2) + "\n")
    (out_dir / "scenario.toml").write_text(scenario_to_toml(res.scenario))
    extra = {"report_final": res.report, "clip_count": res.clip_count.tolist(), "wind": res.extra.get("wind_spec"),
             "compile_time_s": res.compile_time_s}
    if res.scenario.controller.kind == "smc":
        from ..control.smc import designs

        d = designs(res.scenario.controller)
        extra["design"] = {"inner": d.inner.to_dict(), "outer": d.outer.to_dict()}
    (out_dir / "details.json").write_text(json.dumps(extra, indent=2) + "\n")
    if res.log.shape[0] > 0:
        ds = to_dataset(res)
        enc = {v: {"dtype": "float32", "compression": "gzip", "compression_opts": 4} for v in ds.data_vars}
        ds.to_netcdf(out_dir / "timeseries.nc", engine="h5netcdf", encoding=enc)
        if plots:
            from .plots import run_figures

            run_figures(res, out_dir / "figures")
    return m
