"""The comparison report in a real browser: headless Chromium opens comparison.html, built from the
small results folder of test_report.py, and the scoreboard and the figures must render (in the DOM
after load, and as pixels in a screenshot). Skipped where no Chromium is installed (Debian: the
package `chromium`; .ci/run installs it when it can)."""
from __future__ import annotations

import html as htmllib
import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from matplotlib import image as mpimg

from taichi_rods_reports.build import build_report
from test_report import write_small_results

pytestmark = pytest.mark.slow  # a headless browser


WIDTH, HEIGHT = 1280, 2400
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync")
PASS_RGB, FAIL_RGB = (223, 243, 224), (251, 213, 210)  # td.pass and td.fail in the report's CSS
# Run once the page has loaded: what the browser made of the scoreboard and of each figure.
PROBE = """<script>
window.addEventListener("load", function () {
  function box(el) { var r = el.getBoundingClientRect();
    return {top: r.top + window.scrollY, left: r.left + window.scrollX, width: r.width, height: r.height}; }
  var board = document.querySelector("table.scoreboard"), out = {images: [], scoreboard: null};
  if (board) { out.scoreboard = box(board); out.scoreboard.rows = board.rows.length;
    out.scoreboard.cells = board.querySelectorAll("td.pass, td.fail, td.missing").length; }
  document.querySelectorAll("figure img").forEach(function (img) { var b = box(img);
    b.natural_width = img.naturalWidth; b.natural_height = img.naturalHeight; b.complete = img.complete;
    out.images.push(b); });
  var pre = document.createElement("pre"); pre.id = "probe"; pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
});
</script>"""


def _chromium() -> str | None:
    if os.access("/usr/bin/chromium", os.X_OK):
        return "/usr/bin/chromium"
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        if shutil.which(name):
            return shutil.which(name)
    return None


def _browse(binary: str, work: Path, tag: str, page: Path, *extra: str) -> str:
    """Run headless Chromium on a local page with its own profile; its stdout."""
    profile = work / f"profile-{tag}"
    cmd = [binary, *FLAGS, f"--user-data-dir={profile}", f"--window-size={WIDTH},{HEIGHT}", *extra, page.as_uri()]
    env = {**os.environ, "HOME": str(work)}
    try:
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=180, env=env, cwd=work)
    except subprocess.TimeoutExpired:
        pytest.fail(f"chromium did not finish within 180 s: {' '.join(cmd)}")
    assert done.returncode == 0, f"chromium exited {done.returncode}:\n{done.stderr[-3000:]}"
    return done.stdout


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    binary = _chromium()
    if binary is None:
        pytest.skip("no Chromium binary (/usr/bin/chromium or chromium on PATH); on Debian: apt-get install chromium")
    root = tmp_path_factory.mktemp("browser")
    cases, bench = write_small_results(root)
    html_path, _ = build_report(root / "results", bench, root / "out")
    html = html_path.read_text(encoding="utf-8")
    # the page under test unchanged, for the screenshot; a copy with the probe, for the DOM after load
    shot = root / "shot.png"
    _browse(binary, root, "shot", html_path, f"--screenshot={shot}", "--hide-scrollbars",
            "--force-device-scale-factor=1")
    probed = root / "out" / "probed.html"
    probed.write_text(html.replace("</body>", PROBE + "</body>"), encoding="utf-8")
    dom = _browse(binary, root, "dom", probed, "--dump-dom", "--virtual-time-budget=5000")
    found = re.search(r'<pre id="probe">(.*?)</pre>', dom, re.S)
    assert found, f"the probe did not run; the dumped DOM starts: {dom[:500]!r}"
    probe = json.loads(htmllib.unescape(found.group(1)))
    return {"cases": cases, "html": html, "dom": dom, "probe": probe, "shot": shot}


def test_scoreboard_in_rendered_dom(rendered):
    board, cases = rendered["probe"]["scoreboard"], rendered["cases"]
    assert board is not None, "no table.scoreboard in the rendered DOM"
    checks = sum(len(c.checks) for c in cases)
    assert board["rows"] >= checks + 1  # the header, every check, and a row per MISSING case
    assert board["cells"] >= checks
    assert board["width"] > 600 and board["height"] > 20 * checks
    for case in cases:
        for check in case.checks:
            assert f">{check.name}<" in rendered["dom"]


def test_figures_decode_in_the_browser(rendered):
    images = rendered["probe"]["images"]
    assert len(images) == rendered["html"].count("<figure>") >= 3
    for img in images:
        assert img["complete"] and img["natural_width"] > 100 and img["natural_height"] > 100, img
        assert img["width"] > 100 and img["height"] > 50, img  # laid out, not collapsed


def _region(pixels: np.ndarray, box: dict) -> np.ndarray:
    """The pixels of a box (CSS px of the page, the screenshot's pixels at scale 1), clipped to the shot."""
    top, left = max(0, int(box["top"])), max(0, int(box["left"]))
    bottom = min(pixels.shape[0], int(box["top"] + box["height"]))
    right = min(pixels.shape[1], int(box["left"] + box["width"]))
    return pixels[top:bottom, left:right]


def _colours(region: np.ndarray) -> int:
    return len(np.unique(region.reshape(-1, region.shape[-1]), axis=0))


def _near(region: np.ndarray, rgb: tuple[int, int, int]) -> int:
    return int(np.sum(np.all(np.abs(region.astype(int) - rgb) <= 3, axis=-1)))


def test_screenshot_is_not_blank(rendered):
    shot = mpimg.imread(rendered["shot"])
    assert shot.shape[:2] == (HEIGHT, WIDTH)
    pixels = np.round(shot[..., :3] * 255).astype(np.uint8)
    assert np.mean(np.any(pixels < 245, axis=-1)) > 0.03  # the page as a whole is not white
    board = _region(pixels, rendered["probe"]["scoreboard"])
    assert board.size, "the scoreboard is not within the screenshot"
    assert np.mean(np.any(board < 245, axis=-1)) > 0.05 and _colours(board) > 50
    assert _near(board, PASS_RGB) > 200 and _near(board, FAIL_RGB) > 200  # PASS and FAIL cells coloured
    seen = [img for img in rendered["probe"]["images"] if img["top"] + img["height"] <= HEIGHT]
    assert seen, "no figure within the screenshot"
    for img in seen:
        region = _region(pixels, img)
        assert _colours(region) > 30 and np.mean(np.any(region < 200, axis=-1)) > 0.005  # lines, text, axes
