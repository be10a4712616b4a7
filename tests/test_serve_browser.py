"""The playground in a real browser: Debian's headless Chromium driven by Playwright.

The server is started as a user would (``python -m pendubot serve --port 0``).  Playwright
drives the system's ``chromium`` (``executable_path``); it never downloads a browser.
``make test`` installs ``chromium`` when it is missing and it can (root, apt-get).
Set ``PENDUBOT_SCREENSHOT=1`` to also write the README's picture, docs/img/playground.png.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = next((p for p in (shutil.which("chromium"), shutil.which("chromium-browser"),
                             "/usr/bin/chromium") if p and os.access(p, os.X_OK)), None)
if CHROMIUM is None:
    pytest.skip("no chromium on this machine (Debian's chromium package; `make test` installs "
                "it when run as root)", allow_module_level=True)
pytest.importorskip("aiohttp", reason="the serve extra (aiohttp) is not installed")
sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")


@pytest.fixture(scope="module")
def url():
    proc = subprocess.Popen([sys.executable, "-m", "pendubot", "serve", "--port", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": str(ROOT / "src")})
    try:
        line = proc.stdout.readline()
        m = re.search(r"(http://127\.0\.0\.1:\d+/)", line)
        assert m, f"no address printed: {line!r} {proc.stderr.read() if proc.poll() else ''}"
        yield m.group(1)
    finally:
        proc.terminate()
        proc.wait(timeout=30)


@pytest.fixture(scope="module")
def browser():
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        yield b
        b.close()


class Page:
    """A page of the playground with its console errors collected."""

    def __init__(self, browser, url):
        self.page = browser.new_page(viewport={"width": 1280, "height": 860})
        # every wait may meet a server that compiles a law, on a machine busy with other
        # tests: two minutes, not Playwright's default 30 s
        self.page.set_default_timeout(120_000)
        self.errors: list[str] = []
        self.page.on("console", lambda m: m.type == "error" and self.errors.append(m.text))
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.page.goto(url)

    def stats(self) -> dict:
        return self.page.evaluate("() => JSON.parse(JSON.stringify(window.pendubotStats))")

    def history(self) -> dict:
        return {k: np.array(v) for k, v in self.page.evaluate(
            "() => JSON.parse(JSON.stringify(window.pendubotHistory))").items()}

    def wait_sim_time(self, t: float, timeout: float = 120_000) -> None:
        self.page.wait_for_function(f"() => window.pendubotStats.t >= {t}", timeout=timeout)

    def close(self) -> None:
        self.page.close()


@pytest.fixture
def page(browser, url):
    p = Page(browser, url)
    yield p
    p.close()


def test_page_opens_running_the_arm_moves_and_q2_follows_y_ref(page):
    page.wait_sim_time(1.0)
    arm = page.page.locator("#arm")
    first = arm.screenshot()
    page.page.wait_for_timeout(400)
    second = arm.screenshot()
    assert first != second  # the arm is drawn at another pose
    page.wait_sim_time(6.0)
    h = page.history()
    late = h["t"] >= 2.0  # after the start-up transient
    assert late.sum() > 50
    err = np.abs(h["q2"][late] - h["y_ref"][late])
    assert err.mean() < 0.2  # the paper's TS tracking: 0.075 rad on average over 20 s
    assert np.corrcoef(h["q2"][late], h["y_ref"][late])[0, 1] > 0.9
    shown = page.page.locator("#clock").inner_text()
    assert float(re.search(r"t = ([\d.]+)", shown).group(1)) >= 6.0
    stats = page.stats()
    print(f"\nbrowser: {stats['fps']:.0f} distinct frames drawn per second "
          f"({stats['framesDrawn']} drawn, {stats['framesReceived']} received)")
    if os.environ.get("PENDUBOT_SCREENSHOT"):
        out = ROOT / "docs" / "img" / "playground.png"
        out.parent.mkdir(parents=True, exist_ok=True)
        page.page.screenshot(path=str(out))
    assert page.errors == []


def test_push_shows_in_the_plot(page):
    page.wait_sim_time(1.0)
    page.page.fill("#push-amplitude", "4")
    page.page.fill("#push-duration", "0.3")
    page.page.click("#push")
    page.page.wait_for_function("() => window.pendubotStats.pushes.length === 1")
    t_push = page.stats()["pushes"][0]["t"]
    page.wait_sim_time(t_push + 1.0)
    h = page.history()
    before = (h["t"] >= t_push - 0.5) & (h["t"] < t_push)
    during = (h["t"] >= t_push) & (h["t"] < t_push + 0.3)
    assert before.any() and during.any()
    # the pulse adds 4 N m at the shoulder: the plotted tau leaves its range before the push
    assert h["tau"][during].max() > h["tau"][before].max() + 0.5
    assert page.errors == []


def test_switching_the_controller_and_a_bad_value(page):
    page.wait_sim_time(0.5)
    page.page.select_option("#controller", "smr")
    page.page.wait_for_function("() => window.pendubotStats.controller === 'smr'",
                                timeout=120_000)
    t_switch = page.stats()["t"]
    page.wait_sim_time(t_switch + 1.0)
    h = page.history()
    assert np.all(np.diff(h["t"]) > 0)  # it went on, no restart
    page.page.fill("#torque_noise", "-3")
    page.page.press("#torque_noise", "Enter")
    page.page.wait_for_function("() => window.pendubotStats.errors.length > 0")
    assert "torque_noise" in page.page.locator("#message").inner_text()
    t_err = page.stats()["t"]
    page.wait_sim_time(t_err + 0.5)  # still running
    assert page.errors == []


def test_tabs_are_independent_sessions(browser, url):
    a, b = Page(browser, url), Page(browser, url)
    try:
        a.wait_sim_time(0.5)
        b.wait_sim_time(0.5)
        assert a.stats()["session"] != b.stats()["session"]
        a.page.click("#pause")
        a.page.wait_for_function("() => !window.pendubotStats.running")
        a.page.wait_for_timeout(300)
        ta, tb = a.stats()["t"], b.stats()["t"]
        b.wait_sim_time(tb + 1.0)
        assert a.stats()["t"] == pytest.approx(ta, abs=0.05)  # a stays paused
        a.page.click("#start")
        a.wait_sim_time(ta + 0.5)
        assert a.errors == [] and b.errors == []
    finally:
        a.close()
        b.close()
