"""Writing a run to disk: metrics.json, the time series (NetCDF-4 with units), scenario.toml.

NetCDF-4 (HDF5) is self-describing and opens in xarray/pandas
(``xarray.open_dataset("timeseries.nc")``) and in MATLAB (``ncread``/``ncinfo``).

A run folder is written *atomically*: every file goes into a temporary folder beside the
destination (``.<name>.tmp-<pid>-<random>``), which is renamed onto the destination only
when complete. A reader therefore sees the whole previous run or the whole new one, never a
mixture, and a write error (disk full, read-only folder) leaves the destination untouched.
"""

from __future__ import annotations

import ctypes
import errno
import json
import math
import os
import shutil
import uuid
from pathlib import Path

from ..errors import ConfigError, OutputError
from ..scenarios.schema import scenario_to_toml

#: Files of a run folder (figures/ besides).
RUN_FILES = ("metrics.json", "scenario.toml", "details.json", "timeseries.nc")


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
                     "failure": dumps_json(res.failure), "source": "octoftc"})
    return ds


# -- JSON without NaN / Infinity ----------------------------------------------------------
def json_safe(obj, reasons: dict | None = None, path: str = ""):
    """A copy of ``obj`` that is valid JSON: every non-finite float becomes ``None`` and
    ``reasons[dotted.path]`` says what it was (``"nan"``, ``"inf"``, ``"-inf"``); numpy
    scalars and arrays become Python numbers and lists."""
    import numpy as np

    if reasons is None:
        reasons = {}
    if isinstance(obj, dict):
        return {k: json_safe(v, reasons, f"{path}.{k}" if path else str(k)) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, np.ndarray)):
        return [json_safe(v, reasons, f"{path}[{i}]") for i, v in enumerate(list(obj))]
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        if not math.isfinite(v):
            reasons[path] = "nan" if v != v else ("inf" if v > 0 else "-inf")
            return None
        return v
    return obj


def dumps_json(obj, indent: int | None = None) -> str:
    """``json.dumps`` that never writes NaN/Infinity (they become null; see :func:`json_safe`)."""
    return json.dumps(json_safe(obj), indent=indent, allow_nan=False)


def safe_metrics(m: dict) -> dict:
    """The metrics as valid JSON: non-finite values are null and ``non_finite`` (present only
    then) maps each such metric to ``"nan"``, ``"inf"`` or ``"-inf"``."""
    reasons: dict = {}
    out = json_safe(m, reasons)
    if reasons:
        out["non_finite"] = {k: f"{v}: not representable in JSON, written as null" for k, v in reasons.items()}
    return out


# -- atomic files ---------------------------------------------------------------------------
def check_out_file(path: str | Path, option: str = "--out", suffixes: tuple = ()) -> Path:
    """Check, before the work, that the file ``path`` can be written: its suffix is one of
    ``suffixes`` (ConfigError, exit 2), it is not a folder, and its folder exists or can be
    created and is writable (OutputError naming the path, exit 4)."""
    path = Path(path)
    if suffixes and path.suffix.lower() not in suffixes:
        raise ConfigError(f"{option} = '{path}': the file must end in {' or '.join(suffixes)}", field=option,
                          value=str(path))
    try:
        if path.is_dir():
            raise IsADirectoryError(errno.EISDIR, "is a folder (give a file name)", str(path))
        path.parent.mkdir(parents=True, exist_ok=True)
        probe = path.parent / f".{path.name}.probe-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        probe.touch()
        probe.unlink()
    except OSError as exc:
        raise OutputError(f"{option} '{path}' cannot be written: {exc.strerror or exc}", path=path) from None
    return path


def atomic_write(path: str | Path, write, option: str = "--out") -> Path:
    """``write(tmp)`` into a temporary file beside ``path`` (same suffix), then rename it onto
    ``path``: a reader sees the previous file or the new one, never a half-written one. An
    OSError is an OutputError naming the path (the previous file stays); any other exception
    (KeyboardInterrupt included) also removes the temporary file and propagates."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}{path.suffix}")
    try:
        write(tmp)
        os.replace(tmp, path)
    except OSError as exc:
        raise OutputError(f"{option} '{path}' cannot be written: {exc.strerror or exc}", path=path) from None
    finally:
        try:
            tmp.unlink(missing_ok=True)
        except OSError:
            pass
    return path


# -- atomic folders -----------------------------------------------------------------------
def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _temp_prefix(out: Path) -> str:
    return f".{out.name}.tmp-"


def clean_stale_temporaries(out: Path) -> None:
    """Remove temporary folders beside ``out`` left by a writer that no longer runs."""
    parent = out.parent
    try:
        entries = list(parent.glob(_temp_prefix(out) + "*"))
    except OSError:
        return
    for p in entries:
        try:
            pid = int(p.name[len(_temp_prefix(out)):].split("-")[0])
        except ValueError:
            continue
        if pid != os.getpid() and not _pid_alive(pid):
            shutil.rmtree(p, ignore_errors=True)


def _is_empty_dir(p: Path) -> bool:
    try:
        return p.is_dir() and not any(p.iterdir())
    except OSError:
        return False


def check_out_dir(out: str | Path, overwrite: bool = False, option: str = "--out") -> Path:
    """Check, before flying, that ``out`` can become a results folder; return it.

    Raises ConfigError (exit 2) if ``out`` is a file, the current folder or one of its
    parents, already holds something and ``overwrite`` is False, or if its parent folder
    cannot be created or written (the message names the path and the reason).
    """
    out = Path(out)
    try:
        if out.exists() and not out.is_dir():
            raise ConfigError(f"{option} '{out}' is a file: give a folder (it is created if missing)",
                              field=option, value=str(out))
        res = out.resolve()
        cwd = Path.cwd().resolve()
        if res == cwd or res in cwd.parents:
            raise ConfigError(f"{option} '{out}' is the current folder or one of its parents: give a folder of its "
                              "own for the results", field=option, value=str(out))
        if out.is_dir() and not _is_empty_dir(out) and not overwrite:
            raise ConfigError(f"{option} '{out}' already exists and is not empty: give --overwrite to replace it "
                              "whole, or choose another folder", field=option, value=str(out))
        out.parent.mkdir(parents=True, exist_ok=True)
        probe = out.parent / f"{_temp_prefix(out)}{os.getpid()}-probe-{uuid.uuid4().hex[:8]}"
        probe.mkdir()
        probe.rmdir()
    except OSError as exc:
        raise ConfigError(f"{option} '{out}' cannot be written: {exc.strerror or exc}"
                          f"{f' ({exc.filename})' if exc.filename else ''}", field=option, value=str(out)) from None
    return out


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Atomically swap two paths (Linux renameat2 RENAME_EXCHANGE); False if unsupported."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    rc = fn(_AT_FDCWD, os.fsencode(str(a)), _AT_FDCWD, os.fsencode(str(b)), _RENAME_EXCHANGE)
    if rc == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP if hasattr(errno, "ENOTSUP") else errno.EINVAL):
        return False
    raise OSError(err, os.strerror(err), str(b))


def replace_dir(tmp: Path, out: Path) -> None:
    """Put the complete folder ``tmp`` at ``out``, replacing whatever was there, atomically
    where the system allows (a reader sees the old folder or the new one, never a mixture)."""
    if _is_empty_dir(out):
        out.rmdir()
    if not out.exists():
        os.rename(tmp, out)
        return
    if _exchange(tmp, out):  # now tmp holds the old folder
        shutil.rmtree(tmp, ignore_errors=True)
        return
    old = out.parent / f"{_temp_prefix(out)}{os.getpid()}-old-{uuid.uuid4().hex[:8]}"
    os.rename(out, old)
    os.rename(tmp, out)
    shutil.rmtree(old, ignore_errors=True)


def _fsync_tree(root: Path) -> None:
    for dirpath, _, files in os.walk(root):
        for f in files:
            fd = os.open(os.path.join(dirpath, f), os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)


def _write_files(res, d: Path, plots: bool) -> dict:
    m = safe_metrics(res.metrics)
    (d / "metrics.json").write_text(json.dumps(m, indent=2, allow_nan=False) + "\n")
    (d / "scenario.toml").write_text(scenario_to_toml(res.scenario))
    extra = {"report_final": res.report, "clip_count": res.clip_count.tolist(), "wind": res.extra.get("wind_spec"),
             "compile_time_s": res.compile_time_s}
    from ..sim.registry import kind_module

    report = getattr(kind_module("controller", res.scenario.controller.kind), "design_report", None)
    if report is not None:  # the controller kind's own design summary (hook)
        extra["design"] = report(res.scenario.controller)
    (d / "details.json").write_text(dumps_json(extra, indent=2) + "\n")
    if res.log.shape[0] > 0:
        ds = to_dataset(res)
        enc = {v: {"dtype": "float32", "compression": "gzip", "compression_opts": 4} for v in ds.data_vars}
        ds.to_netcdf(d / "timeseries.nc", engine="h5netcdf", encoding=enc)
        if plots:
            from .plots import run_figures

            run_figures(res, d / "figures")
    return m


def write_run(res, out_dir: Path, plots: bool = True, overwrite: bool = True) -> dict:
    """Write metrics.json, timeseries.nc, scenario.toml, details.json (and figures/) for one
    run into ``out_dir``, atomically; return the metrics as written.

    Everything is written into a temporary folder beside ``out_dir`` and renamed onto it when
    complete: an existing ``out_dir`` is replaced whole (no file of an older run survives
    beside the new ones). With ``overwrite=False`` an existing non-empty ``out_dir`` is
    refused (:class:`~octoftc.errors.ConfigError`).

    ``metrics.json`` is strict JSON: a non-finite metric is ``null`` and the ``non_finite``
    entry gives the reason.

    Raises
    ------
    ConfigError
        ``out_dir`` is a file, or exists and ``overwrite`` is False.
    OutputError
        Writing failed (disk full, permissions, ...); the message names the path. Nothing of
        this run is left at ``out_dir``, and the temporary folder is removed.
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"'{out}' is a file: give a folder for the results", field="out", value=str(out))
    if not overwrite and out.is_dir() and not _is_empty_dir(out):
        raise ConfigError(f"'{out}' already exists and is not empty (overwrite=False)", field="out", value=str(out))
    tmp = None
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        clean_stale_temporaries(out)
        tmp = out.parent / f"{_temp_prefix(out)}{os.getpid()}-{uuid.uuid4().hex[:8]}"
        tmp.mkdir()
        m = _write_files(res, tmp, plots)
        _fsync_tree(tmp)
        replace_dir(tmp, out)
        tmp = None
        return m
    except OSError as exc:
        where = exc.filename or (tmp if tmp is not None else out)
        raise OutputError(f"cannot write the results to '{out}': {exc.strerror or exc} ({where}); nothing was "
                          f"written there", path=out) from None
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
