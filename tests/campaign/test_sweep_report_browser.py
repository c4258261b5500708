"""The campaign report in a real browser (headless Chromium): the plots render, no console
error appears, the filters work, and a screenshot is saved.

Runs when Chromium is installed (Debian: ``apt-get install chromium``); otherwise it is
skipped with the reason. The screenshot goes to ``$OCTOFTC_SCREENSHOT_DIR`` when set, else
to the test's temporary folder.
"""

from __future__ import annotations

import html as _html
import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

pytest.importorskip("plotly")

from octoftc.campaign.plots import CATEGORIES  # noqa: E402

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")

#: Injected first into <head>: records window errors, unhandled rejections and console.error;
#: after load it applies one filter through the page's own script and writes the results
#: into attributes of <body> for --dump-dom.
_PROBE = """<script>
window.__errs = [];
window.addEventListener('error', function (e) { window.__errs.push('error: ' + e.message); });
window.addEventListener('unhandledrejection', function (e) { window.__errs.push('rejection: ' + e.reason); });
(function () { var ce = console.error; console.error = function () {
  window.__errs.push('console.error: ' + Array.prototype.join.call(arguments, ' '));
  ce.apply(console, arguments); }; })();
window.addEventListener('load', function () { setTimeout(function () {
  var b = document.body;
  b.setAttribute('data-main-svg', String(document.querySelectorAll('.main-svg').length));
  b.setAttribute('data-plots', String(document.querySelectorAll('.js-plotly-plot').length));
  try {
    b.setAttribute('data-count', document.getElementById('filter-count').textContent);
    if (window.__filter) {
      window.octoftcReport.applyFilter(window.__filter[0], window.__filter[1]);
      b.setAttribute('data-count-filtered', document.getElementById('filter-count').textContent);
      b.setAttribute('data-rms-n', String(document.getElementById('distribution').data[0].y.length));
    }
    var m = document.getElementById('survivability');
    for (var c = 0; c < m.data.length; c++) {
      if (m.data[c].meta === 'hover') { Plotly.Fx.hover(m, [{curveNumber: c, pointNumber: 0}]); break; }
    }
    var h = document.querySelectorAll('.hoverlayer .hovertext');
    b.setAttribute('data-hover', h.length ? h[0].textContent : '');
  } catch (e) { window.__errs.push('probe: ' + e.message); }
  b.setAttribute('data-errors', JSON.stringify(window.__errs));
}, 300); });
</script>"""


def _chromium(*args, timeout=90):
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", "--no-first-run",
           "--disable-extensions", "--enable-logging=stderr", "--v=0", "--virtual-time-budget=5000", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)


def _probe(page: Path, filter_=None) -> tuple[dict, str]:
    text = page.read_text(encoding="utf-8")
    inject = _PROBE
    if filter_ is not None:
        inject = f"<script>window.__filter = {json.dumps(filter_)};</script>" + inject
    probed = page.with_name(page.stem + "-probe.html")
    probed.write_text(text.replace("<head>", "<head>" + inject, 1), encoding="utf-8")
    p = _chromium("--dump-dom", probed.as_uri())
    m = re.search(r"<body([^>]*)>", p.stdout)
    assert m, f"no DOM from Chromium (exit {p.returncode}): {p.stderr[-2000:]}"
    attrs = {k: _html.unescape(v) for k, v in re.findall(r'data-([a-z-]+)="([^"]*)"', m.group(1))}
    uncaught = [ln for ln in p.stderr.splitlines() if "CONSOLE" in ln and "Uncaught" in ln]
    return attrs, "\n".join(uncaught)


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    if CHROMIUM is None:
        pytest.skip("headless Chromium is not installed (Debian: apt-get install chromium); the browser check "
                    "of the sweep report is skipped")
    from test_sweep_report import make_small_sweep

    from octoftc.campaign.report_html import write_sweep_report
    from octoftc.campaign.store import load_results

    d = tmp_path_factory.mktemp("browser")
    make_small_sweep(d / "sweep")
    return write_sweep_report(d / "sweep", d / "report.html"), load_results(d / "sweep")


def test_probe_catches_console_errors(tmp_path):
    """The check itself can fail: a page with a console.error and an uncaught throw."""
    if CHROMIUM is None:
        pytest.skip("headless Chromium is not installed (Debian: apt-get install chromium)")
    bad = tmp_path / "bad.html"
    bad.write_text("<!DOCTYPE html><html><head></head><body><p>x</p><script>console.error('boom-1');"
                   "throw new Error('boom-2');</script></body></html>")
    attrs, uncaught = _probe(bad)
    errs = json.loads(attrs["errors"])
    assert any("boom-1" in e for e in errs) and any("boom-2" in e for e in errs)
    assert "boom-2" in uncaught


def test_report_renders_without_console_errors(report, tmp_path):
    page, df = report
    attrs, uncaught = _probe(page, ["effectiveness_level", 0.6])
    assert json.loads(attrs["errors"]) == [], attrs["errors"]
    assert uncaught == ""
    assert int(attrs["plots"]) == 2 and int(attrs["main-svg"]) >= 2  # plotly drew both figures
    assert attrs["count"] == f"{len(df)} of {len(df)} runs shown"
    # hovering a ring shows its tooltip (the first set of the first category present)
    from octoftc.campaign.report_html import set_summaries

    sets = set_summaries(df)
    first_cat = next(k for k, _, _ in CATEGORIES if any(r["category"] == k for r in sets))
    rec = next(r for r in sets if r["category"] == first_cat)
    assert attrs["hover"].startswith(f"set {rec['set']}"), attrs["hover"]
    assert f"mode: {rec['mode_predicted']}" in attrs["hover"] and "largest tilt:" in attrs["hover"]
    # a filter applied by the page script (as the dropdown does) shows the matching runs only
    sel = df[df["effectiveness_level"] == 0.6]
    assert attrs["count-filtered"] == f"{len(sel)} of {len(df)} runs shown"
    assert int(attrs["rms-n"]) == int((sel["completed"] & sel["position_rms_error_m"].notna()).sum())
    # screenshot
    shots = Path(os.environ.get("OCTOFTC_SCREENSHOT_DIR", tmp_path))
    shots.mkdir(parents=True, exist_ok=True)
    png = shots / "sweep_report.png"
    p = _chromium("--window-size=1300,1500", f"--screenshot={png}", page.as_uri())
    assert png.is_file(), p.stderr[-2000:]
    from PIL import Image

    im = Image.open(png).convert("RGB")
    assert im.size == (1300, 1500)
    colours = im.getcolors(maxcolors=1 << 20)
    assert colours is not None and len(colours) > 50  # not a blank page
