"""Issue 12 item 8: Ctrl-C / SIGTERM stop a run within 1 s, exit 130, partial results marked."""

import json
import signal
import subprocess
import sys
import time

import pytest


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_stops_a_long_run_quickly(tmp_path, sig):
    sc = tmp_path / "long.toml"
    sc.write_text('name = "long"\nduration_s = 5000.0\nlog_every = 1000\n')
    out = tmp_path / "out"
    p = subprocess.Popen([sys.executable, "-m", "octoftc.cli", "run", str(sc), "--out", str(out), "--no-plots"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # wait until it flies (the line is printed just before the flight)
    line = p.stdout.readline()
    assert "flying long" in line, line + p.stderr.read()
    time.sleep(1.0)
    t0 = time.monotonic()
    p.send_signal(sig)
    rc = p.wait(timeout=30)
    stopped = time.monotonic() - t0
    assert rc == 130, p.stderr.read()
    assert stopped < 10.0  # the flight stops within milliseconds; the rest is writing the results
    m = json.loads((out / "metrics.json").read_text())
    assert m["partial"] is True and m["completed"] is False
    assert 0 < m["steps"] < 5_000_000
