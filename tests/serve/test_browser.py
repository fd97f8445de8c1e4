"""The workbench in a real headless Chromium (Debian's, through Playwright): a link opens
and starts a run, the plots fill and the mechanism moves (screenshots compared over
time), an override of the desired force is followed by the measured force (in the run's
record), bad input shows in the page. Every wait is for the page's state, with generous
hang guards, polled on a timer (a headless tab may never run requestAnimationFrame, which
Playwright polls with by default). COSIM_WRITE_SCREENSHOTS=1 keeps the page's screenshot in docs/figures/."""
import csv
import json
import os
import urllib.request
from pathlib import Path

import pytest

pytestmark = [pytest.mark.browser, pytest.mark.fmu]
ROOT = Path(__file__).resolve().parents[2]
GUARD_MS = 300_000
FORCE = 0.25   # the desired force set from the page [N]


def _t(page) -> float:
    return page.evaluate("window.workbench.t.length ? window.workbench.t.at(-1) : -1")


def _pause(page):
    page.click("#pause")
    page.wait_for_function("document.getElementById('status').textContent === 'paused'",
                           timeout=GUARD_MS, polling=100)
    page.wait_for_timeout(300)  # the samples sent before the pause are drawn


def _shots(page):
    return {k: page.locator(sel).screenshot() for k, sel in
            (("mechanism", "#mechanism"), ("force", "#plot-force"))}


def test_a_link_starts_a_run_that_the_page_shows_and_steers(server, browser, tmp_path):
    """Paused for each screenshot and for the override, so that how fast this machine
    steps and draws changes nothing."""
    page = browser.pages[0] if browser.pages else browser.new_page()
    errors = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(f"{server.base}/?run=rigid-15s&stop=15&real_time=2")
    page.wait_for_function("window.workbench.t.length > 5", timeout=GUARD_MS, polling=100)
    _pause(page)
    first = _shots(page)
    n_first = page.evaluate("window.workbenchPlots.force.data[0].length")
    t_first = _t(page)
    page.click("#resume")
    page.wait_for_function(f"window.workbench.t.at(-1) >= {t_first + 1.0}",
                           timeout=GUARD_MS, polling=100)
    _pause(page)
    later = _shots(page)
    assert not errors, errors
    assert later["mechanism"] != first["mechanism"], "the mechanism did not move"
    assert later["force"] != first["force"], "the force plot did not change"
    assert page.evaluate("window.workbenchPlots.force.data[0].length") > n_first
    page.click("#resume")

    # steer: the desired force from the page, once the run is past 2 s
    page.wait_for_function("window.workbench.t.at(-1) >= 2.0", timeout=GUARD_MS, polling=100)
    _pause(page)
    page.fill("#force", str(FORCE))
    page.click("#setforce")
    page.wait_for_function("document.getElementById('message').textContent.includes("
                           "'from the next step')", timeout=GUARD_MS, polling=100)
    page.evaluate("window.workbench.t_override = window.workbench.t.at(-1)")
    page.click("#resume")
    page.wait_for_function("document.querySelector('#overrides li') !== null",
                           timeout=GUARD_MS, polling=100)
    if os.environ.get("COSIM_WRITE_SCREENSHOTS") == "1":
        page.wait_for_function("window.workbench.t.at(-1) >= window.workbench.t_override + 1.5",
                               timeout=GUARD_MS, polling=100)
        page.screenshot(path=str(ROOT / "docs" / "figures" / "workbench.png"), full_page=True)
    page.wait_for_function("document.getElementById('status').textContent === 'completed'",
                           timeout=GUARD_MS, polling=100)
    rid = page.evaluate("window.workbench.run")
    with urllib.request.urlopen(f"{server.base}/runs/{rid}/rigid-15s.json", timeout=60) as r:
        doc = json.load(r)
    assert [o["name"] for o in doc["overrides"]] == ["controller.force_ref"]
    t_ov = doc["overrides"][0]["t"]
    assert doc["overrides"][0]["value"] == FORCE and 2.0 <= t_ov < 13.0  # the settling below needs time left
    assert doc["real_time"]["factor"] == 2.0
    with urllib.request.urlopen(f"{server.base}/runs/{rid}/rigid-15s.csv", timeout=60) as r:
        rows = list(csv.reader(r.read().decode().splitlines()))
    names = [h.split(" [")[0] for h in rows[0]]
    data = [[float(x) for x in row] for row in rows[1:]]
    ti, fd, fa = (names.index(n) for n in ("time", "controller.force_des",
                                            "environment.force_normal"))
    assert all(row[fd] == FORCE for row in data if row[ti] > t_ov + 0.01)
    settled = [row[fa] for row in data if row[ti] > t_ov + 1.5]
    assert settled and abs(sum(settled) / len(settled) - FORCE) < 0.03, \
        "the measured force did not follow the desired force set from the page"

    # any recorded variable added to the plots; the finished run overlaid (dashed)
    page.select_option("#addvar", "plant.beam_deflection")
    page.wait_for_function("window.workbenchPlots.extra.series.length === 2 && "
                           "window.workbenchPlots.extra.data[1].length > 100",
                           timeout=GUARD_MS, polling=100)
    page.wait_for_function(f"[...document.querySelectorAll('#overlay option')]"
                           f".some(o => o.value === '{rid}')", timeout=GUARD_MS, polling=100)
    page.select_option("#overlay", rid)
    page.wait_for_function("window.workbenchPlots.force.series.length === 4 && "
                           "window.workbenchPlots.force.data[3].some(v => v > 0.2)",
                           timeout=GUARD_MS, polling=100)


def test_bad_input_gets_a_message_in_the_page(server, browser):
    page = browser.new_page()
    page.goto(server.base + "/")
    page.wait_for_function("document.getElementById('scenario').options.length > 0",
                           timeout=GUARD_MS, polling=100)
    page.fill("#stop", "-1")
    page.click("#run")
    page.wait_for_function("document.getElementById('message').textContent !== ''",
                           timeout=GUARD_MS, polling=100)
    assert "stop: -1 is out of range" in page.text_content("#message")
    page.close()
