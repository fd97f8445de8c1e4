"""A `cosim serve` in a subprocess for the workbench's tests (its URL read from its first
line), stopped by SIGTERM at the end; and Debian's Chromium through Playwright."""
import os
import shutil
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"


class Server:
    def __init__(self, args, tmp: Path):
        self.out = tmp / "runs"
        cmd = [sys.executable, "-m", "cosim.cli", "serve", "--port", "0", "--out",
               str(self.out), *args]
        self.proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True)
        self.lines = []
        got = threading.Event()

        def read():
            for line in self.proc.stdout:
                self.lines.append(line)
                if "the workbench is at" in line:
                    self.url = line.split(" at ", 1)[1].strip()
                    got.set()
            got.set()
        threading.Thread(target=read, daemon=True).start()
        if not got.wait(300) or not hasattr(self, "url"):  # a hang guard only
            self.stop()
            raise RuntimeError("cosim serve did not start:\n" + "".join(self.lines))
        self.base = self.url.split("?")[0].rstrip("/")

    def stop(self):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(60)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


@pytest.fixture(scope="module")
def controllers(tmp_path_factory):
    """A folder with a user's controller: here the shipped one's native build, copied."""
    from cosim import api
    built = api.build(["HybridController"], native=True, platforms="linux64")
    d = tmp_path_factory.mktemp("controllers")
    shutil.copy(built["HybridController"], d / "MyController.fmu")
    return d


@pytest.fixture(scope="module")
def server(tmp_path_factory, controllers):
    s = Server(["--controllers", str(controllers), "--workers", "2"],
               tmp_path_factory.mktemp("serve"))
    yield s
    s.stop()


def browser_or_skip():
    if not os.path.exists(CHROMIUM):
        pytest.skip("no chromium (apt-get install chromium; .ci/run installs it)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("playwright is not installed (pip install -e '.[test]')")
    return sync_playwright


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    """A headless Chromium page context: the system browser, a fresh profile, no network
    beyond loopback."""
    sync_playwright = browser_or_skip()
    with sync_playwright() as p:
        ctx = p.chromium.launch_persistent_context(
            str(tmp_path_factory.mktemp("chromium-profile")), executable_path=CHROMIUM,
            headless=True, viewport={"width": 1280, "height": 1000},
            args=["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                  "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync",
                  # a tab the test drives is never a background tab to be throttled
                  "--disable-background-timer-throttling", "--disable-renderer-backgrounding",
                  "--disable-backgrounding-occluded-windows"])
        yield ctx
        ctx.close()
