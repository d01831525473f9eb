"""Optional: the report renders in headless Chromium with every image decoded and no console
messages. Skips when Chromium is not installed (Debian: apt-get install chromium)."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest
from typer.testing import CliRunner

from terrainctl.cli.main import app

CHROMIUM = next((p for p in (shutil.which("chromium"), shutil.which("chromium-browser"),
                             shutil.which("google-chrome")) if p), None)
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="Chromium not installed")

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run",
         "--enable-logging=stderr", "--v=0"]

# Appended to a copy of the report (the report itself carries no script): after load, count
# images that did not decode and record script errors, where --dump-dom can read them.
_PROBE = ("<script>window.__errs=[];window.addEventListener('error',function(e){"
          "window.__errs.push(String(e.message||e.type))},true);"
          "window.addEventListener('load',function(){var im=[].slice.call(document.images);"
          "var bad=im.filter(function(i){return !(i.complete&&i.naturalWidth>0)}).length;"
          "var p=document.createElement('pre');p.id='probe';p.textContent='images='+im.length+"
          "' broken='+bad+' errors='+window.__errs.length;document.body.appendChild(p)});"
          "</script>")


def _chromium(args: list[str], profile: Path, timeout: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={profile}", *args],
                          capture_output=True, text=True, timeout=timeout)


def _probe(html_path: Path, tmp: Path) -> tuple[dict[str, int], list[str]]:
    probe = tmp / f"probe_{html_path.name}"
    probe.write_text(html_path.read_text().replace("</body>", _PROBE + "</body>"))
    res = _chromium(["--dump-dom", probe.as_uri()], tmp / f"profile_{html_path.stem}")
    m = re.search(r'<pre id="probe">images=(\d+) broken=(\d+) errors=(\d+)</pre>', res.stdout)
    assert m, f"probe did not run: {res.stderr[-500:]}"
    console = [ln for ln in res.stderr.splitlines() if ":CONSOLE" in ln]
    return {"images": int(m[1]), "broken": int(m[2]), "errors": int(m[3])}, console


def test_report_renders_in_chromium(tmp_path, robot_csv, make_robot_log):
    # Two runs: their overview details are folded, and their images must still load.
    second = make_robot_log(tmp_path / "second.csv", seed=5)
    out = tmp_path / "report.html"
    res = CliRunner().invoke(app, ["report", str(robot_csv), str(second), "-o", str(out)])
    assert res.exit_code == 0, res.stderr
    counts, console = _probe(out, tmp_path)
    assert counts["images"] == out.read_text().count("<img ") >= 2
    assert counts["broken"] == 0 and counts["errors"] == 0
    assert console == []
    shot = tmp_path / "report.png"
    _chromium([f"--screenshot={shot}", "--window-size=1100,1400", "--hide-scrollbars",
               out.as_uri()], tmp_path / "profile_shot")
    assert shot.read_bytes().startswith(b"\x89PNG") and shot.stat().st_size > 10_000


def test_probe_detects_a_broken_image(tmp_path):
    """The check above can fail: an undecodable image is counted as broken."""
    page = tmp_path / "broken.html"
    page.write_text('<!DOCTYPE html><html><body><img src="data:image/png;base64,AAAA">'
                    "</body></html>")
    counts, _ = _probe(page, tmp_path)
    assert counts["images"] == 1 and counts["broken"] == 1
    assert counts["errors"] == 1  # the failed load also fires an error event
