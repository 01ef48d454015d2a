"""The committed HTML pages in a real browser: headless Chromium, driven over the DevTools protocol.

Every ``results/*/report.html`` and ``results/index.html`` is loaded at a 1280 px
wide window and must show no console error (console API errors, uncaught
exceptions and the browser's own log errors, such as a resource that failed to
load), request nothing but itself and ``data:`` URIs, have every image decoded
with a natural width > 0, and not be wider than the window
(``document.documentElement.scrollWidth <= 1280``). A self-check shows each
check fails on a page built to break it.

The browser is driven through ``--remote-debugging-pipe``: the Chrome DevTools
protocol over file descriptors 3 (commands in) and 4 (replies and events out),
each message a JSON object ended by a NUL byte
(https://chromedevtools.github.io/devtools-protocol/), so no websocket client
and no Python dependency is needed. Chromium is the Debian package ``chromium``
(``.ci/run`` installs it); without it the test fails, it does not skip.
"""

from __future__ import annotations

import json
import os
import re
import select
import shutil
import signal
import subprocess
import time
from pathlib import Path
from typing import Any

import pytest

from auger_uq.outputs.html import markdown_to_html

RESULTS = Path(__file__).resolve().parents[1] / "results"
WIDTH, HEIGHT = 1280, 900  # [px] the window
TIMEOUT = 120.0  # [s] for one reply or page load (two shared cores: be patient, never flaky)
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-extensions", "--remote-debugging-pipe", f"--window-size={WIDTH},{HEIGHT}")
# fd 3 <- our stdin pipe (commands), fd 4 -> our stdout pipe (replies); its own stdout to stderr
PIPE_SHELL = 'exec "$0" "$@" 3<&0 4>&1 0</dev/null 1>&2'

MEASURE = """(async () => {
  const imgs = Array.from(document.images);
  await Promise.all(imgs.map(i => i.decode().catch(() => null)));
  const clipped = e => {
    for (let a = e.parentElement; a; a = a.parentElement) {
      if (getComputedStyle(a).overflowX !== 'visible') return true;
    }
    return false;
  };
  const W = document.documentElement.clientWidth;
  const wide = Array.from(document.body.querySelectorAll('*'))
    .filter(e => e.getBoundingClientRect().right > W + 0.5 && !clipped(e))
    .slice(0, 5).map(e => e.tagName.toLowerCase() + (e.className ? '.' + e.className : ''));
  return JSON.stringify({
    scrollWidth: document.documentElement.scrollWidth, innerWidth: window.innerWidth,
    images: imgs.map(i => ({alt: i.alt.slice(0, 60), naturalWidth: i.naturalWidth,
                            complete: i.complete})),
    wide: wide, title: document.title});
})()"""


class Browser:
    """A headless Chromium and a minimal DevTools-protocol client over its pipe."""

    def __init__(self, executable: str, profile: Path) -> None:
        self.log = profile / "chromium-stderr.log"
        profile.mkdir(parents=True, exist_ok=True)
        with open(self.log, "wb") as err:
            self.proc = subprocess.Popen(
                ["sh", "-c", PIPE_SHELL, executable, *FLAGS,
                 f"--user-data-dir={profile / 'profile'}", "about:blank"],
                stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=err,
                start_new_session=True)  # its own process group: see close()
        self.buffer = b""
        self.next_id = 0
        self.events: list[dict[str, Any]] = []

    def _message(self, deadline: float) -> dict[str, Any]:
        """The next message from the browser (a reply or an event)."""
        fd = self.proc.stdout.fileno()
        while b"\0" not in self.buffer:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([fd], [], [], left)[0]:
                raise TimeoutError(f"Chromium did not answer within {TIMEOUT} s; its log:\n"
                                   + self.log_tail())
            chunk = os.read(fd, 1 << 20)
            if not chunk:
                raise RuntimeError("Chromium closed its DevTools pipe (exit status "
                                   f"{self.proc.poll()}); its log:\n{self.log_tail()}")
            self.buffer += chunk
        raw, self.buffer = self.buffer.split(b"\0", 1)
        return json.loads(raw)

    def send(self, method: str, params: dict[str, Any] | None = None,
             session: str | None = None) -> dict[str, Any]:
        """Send a command and return its result (events that arrive meanwhile are kept)."""
        self.next_id += 1
        message = {"id": self.next_id, "method": method, "params": params or {}}
        if session is not None:
            message["sessionId"] = session
        self.proc.stdin.write(json.dumps(message).encode() + b"\0")
        self.proc.stdin.flush()
        deadline = time.monotonic() + TIMEOUT
        while True:
            reply = self._message(deadline)
            if reply.get("id") == self.next_id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})
            self.events.append(reply)

    def wait_for(self, method: str, session: str) -> None:
        """Wait until the event ``method`` of ``session`` has arrived."""
        deadline = time.monotonic() + TIMEOUT

        def seen() -> bool:
            return any(e.get("method") == method and e.get("sessionId") == session
                       for e in self.events)
        while not seen():
            self.events.append(self._message(deadline))

    def log_tail(self) -> str:
        return "\n".join(self.log.read_text(errors="replace").splitlines()[-20:])

    def close(self) -> None:
        """Ask the browser to quit; if it does not within 20 s, kill its process group."""
        try:
            self.send("Browser.close")
        except (RuntimeError, TimeoutError, OSError):
            pass
        try:
            self.proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, signal.SIGKILL)  # the group this test started, by its id
            self.proc.wait()
        for pipe in (self.proc.stdin, self.proc.stdout):
            try:
                pipe.close()
            except OSError:
                pass


def _console_errors(events: list[dict[str, Any]], session: str) -> list[str]:
    """The errors a DevTools console would show: console.error/assert, uncaught exceptions,
    and the browser's log entries of level error (e.g. a resource that failed to load)."""
    errors = []
    for e in events:
        if e.get("sessionId") != session:
            continue
        params = e.get("params", {})
        if e.get("method") == "Runtime.consoleAPICalled" and params["type"] in ("error", "assert"):
            errors.append("console." + params["type"] + ": " + " ".join(
                str(a.get("value", a.get("description", ""))) for a in params.get("args", [])))
        elif e.get("method") == "Runtime.exceptionThrown":
            details = params["exceptionDetails"]
            errors.append("uncaught: " + details.get("exception", {}).get(
                "description", details.get("text", "")))
        elif e.get("method") == "Log.entryAdded" and params["entry"]["level"] == "error":
            entry = params["entry"]
            errors.append(f"log ({entry.get('source')}): {entry['text']} {entry.get('url', '')}")
    return errors


def _requests(events: list[dict[str, Any]], session: str, url: str) -> list[str]:
    """URLs the page requested other than itself and ``data:`` URIs (not self-contained)."""
    return [e["params"]["request"]["url"] for e in events
            if e.get("sessionId") == session and e.get("method") == "Network.requestWillBeSent"
            and e["params"]["request"]["url"] != url
            and not e["params"]["request"]["url"].startswith("data:")]


def load(browser: Browser, page: Path) -> dict[str, Any]:
    """Load ``page`` in a fresh tab at the window size; what the checks need of it."""
    url = page.resolve().as_uri()
    target = browser.send("Target.createTarget", {"url": "about:blank"})["targetId"]
    session = browser.send("Target.attachToTarget", {"targetId": target,
                                                     "flatten": True})["sessionId"]
    try:
        for domain in ("Page", "Runtime", "Log", "Network"):
            browser.send(f"{domain}.enable", session=session)
        browser.send("Emulation.setDeviceMetricsOverride", {
            "width": WIDTH, "height": HEIGHT, "deviceScaleFactor": 1, "mobile": False},
            session=session)
        nav = browser.send("Page.navigate", {"url": url}, session=session)
        if nav.get("errorText"):
            raise AssertionError(f"{page}: navigation failed: {nav['errorText']}")
        browser.wait_for("Page.loadEventFired", session)
        value = browser.send("Runtime.evaluate", {
            "expression": MEASURE, "awaitPromise": True, "returnByValue": True},
            session=session)["result"]["value"]
        out = json.loads(value)
        out["errors"] = _console_errors(browser.events, session)
        out["requests"] = _requests(browser.events, session, url)
        return out
    finally:
        browser.send("Target.closeTarget", {"targetId": target})
        browser.events = [e for e in browser.events if e.get("sessionId") != session]


def problems(measured: dict[str, Any]) -> list[str]:
    """Every check the page fails, in words (empty: the page passes)."""
    out = [f"console error: {e}" for e in measured["errors"]]
    out += [f"not self-contained: requests {u}" for u in measured["requests"]]
    out += [f"image {i['alt']!r} has natural width {i['naturalWidth']} (not loaded)"
            for i in measured["images"] if not i["naturalWidth"] > 0]
    if measured["scrollWidth"] > WIDTH:
        out.append(f"page is {measured['scrollWidth']} px wide in a {WIDTH} px window "
                   f"(overflowing: {', '.join(measured['wide']) or '?'})")
    return out


@pytest.fixture(scope="module")
def browser(tmp_path_factory: pytest.TempPathFactory):
    executable = shutil.which("chromium") or shutil.which("chromium-browser")
    if executable is None:
        pytest.fail("headless Chromium is needed for the HTML report test and is not installed: "
                    "apt-get install chromium (.ci/run installs it when missing)", pytrace=False)
    b = Browser(executable, tmp_path_factory.mktemp("chromium"))
    try:
        b.send("Browser.getVersion")
        yield b
    finally:
        b.close()


PAGES = sorted(RESULTS.glob("*/report.html")) + [RESULTS / "index.html"]
FIGURE_LINE = re.compile(r"^\s*- `([^`]+\.png)`", re.M)


@pytest.mark.slow
@pytest.mark.parametrize("page", PAGES, ids=[str(p.relative_to(RESULTS)) for p in PAGES])
def test_committed_page_in_chromium(browser: Browser, page: Path) -> None:
    assert page.is_file(), f"{page} is not committed"
    measured = load(browser, page)
    assert not problems(measured), f"{page}:\n" + "\n".join(problems(measured))
    assert measured["innerWidth"] == WIDTH
    report = page.with_suffix(".md")
    expected = len(FIGURE_LINE.findall(report.read_text())) if report.is_file() else 0
    assert len(measured["images"]) == expected, "not every figure of the report is on the page"


@pytest.mark.slow
def test_the_browser_checks_can_fail(browser: Browser, tmp_path: Path) -> None:
    """Pages built to break each check are caught; a converted wide table is not."""
    bad = {
        "wide": '<div style="width: 2000px">too wide</div>',
        "broken": '<img src="nothere.png" alt="broken">',
        "console": "<script>console.error('boom')</script>",
        "throws": "<script>undefinedFunction()</script>",
    }
    found = {}
    for name, body in bad.items():
        path = tmp_path / f"{name}.html"
        path.write_text(f'<!DOCTYPE html><html><head><meta charset="utf-8"><title>{name}</title>'
                        f'<link rel="icon" href="data:,"></head><body>{body}</body></html>')
        found[name] = problems(load(browser, path))
    (wide,) = found["wide"]
    m = re.match(rf"page is (\d+) px wide in a {WIDTH} px window \(overflowing: div", wide)
    assert m is not None and int(m[1]) >= 2000, wide
    assert any("natural width 0" in p for p in found["broken"]), found["broken"]
    assert any("nothere.png" in p and "console error" in p for p in found["broken"])
    assert any("not self-contained" in p for p in found["broken"])
    assert found["console"] == ["console error: console.error: boom"]
    assert len(found["throws"]) == 1 and "undefinedFunction" in found["throws"][0]
    table = "| " + " | ".join(f"column {k}" for k in range(60)) + " |\n|" + "---|" * 60 + "\n"
    wide_table = tmp_path / "table.html"
    wide_table.write_text(markdown_to_html("# Wide\n\n" + table, tmp_path))
    measured = load(browser, wide_table)
    assert problems(measured) == [] and measured["scrollWidth"] <= WIDTH
