"""The daemon's web page in a real browser: Debian's Chromium driven by Playwright, against a real
``mailbot serve --sim`` process (the simulated base and camera, real SQLite, real HTTP).

What a person does with the page: ask for a delivery by typing part of a name without its
accents and picking the suggestion, watch the job go queued, running, delivered without a
reload, press STOP and see it latched, in English and in Spanish. The page must load nothing
from another origin, break no rule of the Content-Security-Policy, and show what people typed
as text (a note holding HTML stays text). The truth about the jobs is read from the queue's
database, not from the page. Screenshots go to ``tests/artifacts/page-*.png``.

A trip of the thesis corridor takes about 70 s in real time: the test that waits for one is
the slow one here.
"""

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path
from urllib.parse import urlsplit

import pytest
from waiting import wait_until

from navigation.daemon.queue import Queue

pytestmark = pytest.mark.skipif(
    shutil.which("chromium") is None,
    reason="needs Debian's Chromium (apt-get install chromium) for Playwright",
)
sync_api = pytest.importorskip("playwright.sync_api")

ARTIFACTS = Path(__file__).parent / "artifacts"
LOGIN = re.compile(r"^login: (?P<url>(?P<base>http://[^/\s]+)/\?token=\S+)$", re.MULTILINE)
TRIP_S = 180.0  # bound on the trip of one delivery (about 70 s)
PAGE_S = 15.0  # bound on the page showing what the daemon says (the stream is at 2 Hz)
POLL_S = 0.1  # between looks at the page: each look is a round trip to the browser
ROBOT_STATES = {"idle", "trip", "waiting", "estop", "needs_homing", "stopped"}
PAYLOAD = '<script>window.pwned=1</script><img src=x onerror="window.pwned=2">'

# every change of each row's .state, in the page (installed after load: no reload may lose it)
RECORD_STATES = """() => {
    window.seenStates = {};
    const record = () => {
        for (const row of document.querySelectorAll("#queue [data-id]")) {
            const state = row.querySelector(".state").textContent;
            const seen = (window.seenStates[row.dataset.id] ||= []);
            if (seen[seen.length - 1] !== state) seen.push(state);
        }
    };
    new MutationObserver(record).observe(
        document.querySelector("#queue"), {subtree: true, childList: true, characterData: true});
    record();
}"""


class Server:
    """A ``mailbot serve --sim --listen 127.0.0.1:0`` process and what it printed."""

    def __init__(self, tmp: Path) -> None:
        self.db = tmp / "mailbot.db"
        self.log = tmp / "serve.log"
        env = {k: v for k, v in os.environ.items() if k not in ("MAILBOT_CONFIG", "NOTIFY_SOCKET")}
        command = [sys.executable, "-m", "navigation.cli.entry", "serve", "--sim"]
        command += ["--db", str(self.db), "--runs", str(tmp / "trips")]
        command += ["--listen", "127.0.0.1:0", "--token-file", str(tmp / "operator.token")]
        with self.log.open("wb") as out:
            self.proc = subprocess.Popen(command, stdout=out, stderr=subprocess.STDOUT, env=env)
        wait_until(self._started, 60, step_s=0.05, what="the daemon's login: line")
        login = LOGIN.search(self.text())
        self.login_url, self.base = login["url"], login["base"]

    def _started(self) -> bool:
        if LOGIN.search(self.text()):
            return True
        if self.proc.poll() is not None:
            pytest.fail(f"mailbot serve ended ({self.proc.returncode}):\n{self.text()}")
        return False

    def text(self) -> str:
        return self.log.read_text(encoding="utf-8", errors="replace")

    def jobs(self) -> dict[int, object]:
        with Queue.open(self.db) as queue:
            return {job.id: job for job in queue.deliveries()}

    def states(self, job: int) -> list[str]:
        with Queue.open(self.db) as queue:
            return [event.state for event in queue.events(job)]

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10)


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    started = Server(tmp_path_factory.mktemp("web"))
    yield started
    started.stop()
    print("--- the daemon's output, last lines:\n" + "\n".join(started.text().splitlines()[-40:]))


@pytest.fixture(scope="module")
def browser():
    ARTIFACTS.mkdir(exist_ok=True)
    with sync_api.sync_playwright() as playwright:
        launched = playwright.chromium.launch(
            executable_path=shutil.which("chromium"), args=["--no-sandbox"]
        )
        yield launched
        launched.close()


class Visit:
    """One browser context logged in through the login link, and what its page did wrong:
    script errors, breaches of the Content-Security-Policy, requests to another origin."""

    def __init__(self, browser, server: Server, locale: str = "en-US", url: str = "") -> None:
        self.context = browser.new_context(locale=locale, viewport={"width": 1280, "height": 900})
        self.page = self.context.new_page()
        self.errors: list[str] = []
        self.urls: list[str] = []
        self.page.on("pageerror", lambda error: self.errors.append(f"script: {error}"))
        self.page.on("console", self._console)
        self.page.on("request", lambda request: self.urls.append(request.url))
        self.page.goto(url or server.login_url)
        self.base = server.base
        # the token is dropped from the address bar (the 303 to /)
        assert self.page.url == f"{server.base}/"
        wait_until(
            lambda: self.text("#robot-state") not in ("", "—") and self.text("#me"),
            PAGE_S,
            step_s=POLL_S,
            what="the page's first robot state and its user",
        )

    def _console(self, message) -> None:
        if message.type == "error" and "Content Security Policy" in message.text:
            self.errors.append(f"CSP: {message.text}")

    def text(self, selector: str) -> str:
        """The element's text, "" when there is none (without waiting for it)."""
        return self.page.evaluate(
            "s => document.querySelector(s)?.textContent.trim() ?? ''", selector
        )

    def visible(self, selector: str) -> bool:
        return self.page.is_visible(selector)

    def pick_recipient(self, typed: str, name: str) -> None:
        self.page.fill("input[name=recipient]", typed)
        option = f"#suggestions .suggestion[data-name='{name}']"
        wait_until(lambda: self.visible(option), PAGE_S, step_s=POLL_S, what=f"{name} offered")
        self.page.click(option)
        assert self.page.input_value("input[name=recipient]") == name
        assert not self.visible("#suggestions")

    def row_where(self, cls: str, text: str) -> str:
        """The data-id of the queue's row whose ``.cls`` reads ``text`` ("" if none)."""
        return self.page.evaluate(
            """([cls, text]) => [...document.querySelectorAll("#queue [data-id]")]
                .find(row => row.querySelector("." + cls).textContent === text)
                ?.dataset.id ?? ''""",
            [cls, text],
        )

    def requested(self, path: str) -> int:
        """How many requests went to ``path`` (a look at the page first lets Playwright hand
        over the request events that came meanwhile)."""
        self.page.evaluate("0")
        return sum(urlsplit(url).path == path for url in self.urls)

    def state_of(self, job: str) -> str:
        return self.text(f"#queue [data-id='{job}'] .state")

    def check(self) -> None:
        """Nothing went wrong, and nothing came from another origin."""
        assert self.errors == []
        foreign = [u for u in self.urls if not u.startswith((f"{self.base}/", "data:"))]
        assert foreign == []

    def shot(self, name: str) -> None:
        self.page.screenshot(path=ARTIFACTS / f"page-{name}.png", full_page=True)

    def close(self) -> None:
        self.context.close()


@pytest.fixture
def visit(browser, server):
    opened: list[Visit] = []

    def open_(locale: str = "en-US", url: str = "") -> Visit:
        opened.append(Visit(browser, server, locale, url))
        return opened[-1]

    yield open_
    for each in opened:
        each.close()


def test_the_page_is_small_and_english_for_an_english_browser(visit):
    one = visit("en-US")
    assert one.page.evaluate("document.documentElement.lang") == "en"
    assert one.text("#deliver [type=submit]") == "Request delivery"
    wait_until(
        lambda: one.page.evaluate("document.querySelector('#camera').naturalWidth") > 0,
        PAGE_S,
        step_s=POLL_S,
        what="the camera's first picture",
    )
    # the first load: the page, its script and style, the API's answers, a map and a frame
    sent_b = one.page.evaluate(
        """() => [...performance.getEntriesByType("navigation"),
                  ...performance.getEntriesByType("resource")]
                 .reduce((sum, entry) => sum + entry.transferSize, 0)"""
    )
    assert 0 < sent_b <= 300_000
    one.check()


def test_an_unknown_recipient_shows_the_closest_names_to_click(visit, server):
    one = visit()
    before = len(server.jobs())
    one.page.fill("input[name=recipient]", "Maria Nunes")
    assert not one.visible("#suggestions")  # no name starts so: nothing offered
    one.page.click("#deliver [type=submit]")
    closest = "#deliver-error .closest-name[data-name='María Núñez']"
    wait_until(lambda: one.visible(closest), PAGE_S, step_s=POLL_S, what="the closest names")
    assert "Maria Nunes" in one.text("#deliver-error .error-text")
    one.shot("unknown")
    one.page.click(closest)
    assert one.page.input_value("input[name=recipient]") == "María Núñez"
    assert not one.visible("#deliver-error")
    assert len(server.jobs()) == before  # nothing was queued
    one.check()


def test_a_delivery_from_the_form_goes_queued_running_delivered_without_a_reload(visit, server):
    one = visit()
    one.page.evaluate(RECORD_STATES)
    one.pick_recipient("nunez", "María Núñez")
    one.page.fill("input[name=sender]", "Recepción")
    one.page.fill("input[name=note]", "Sobre A4")
    one.page.click("#deliver [type=submit]")
    wait_until(
        lambda: one.row_where("note", "Sobre A4"), PAGE_S, step_s=POLL_S, what="the job's row"
    )
    job = one.row_where("note", "Sobre A4")
    ours = server.jobs()[int(job)]
    assert (ours.recipient, ours.sender, ours.note) == ("María Núñez", "Recepción", "Sobre A4")
    row = f"#queue [data-id='{job}']"
    assert one.text(f"{row} .recipient") == "María Núñez"
    wait_until(
        lambda: one.state_of(job) == "delivered",
        TRIP_S,
        step_s=0.5,
        what=f"job {job} delivered on the page",
    )
    assert one.page.evaluate("window.seenStates")[job] == ["queued", "running", "delivered"]
    assert server.states(int(job)) == ["queued", "running", "delivered"]
    assert one.text(f"{row} .attempts") == "1"
    assert one.text(f"{row} .door") == "door R2"
    assert not one.visible(f"{row} .cancel")  # only a queued job has one
    assert one.text("#robot-state") in ROBOT_STATES
    wait_until(
        lambda: one.requested("/api/camera.jpg") >= 10 and one.requested("/api/map.svg") >= 5,
        PAGE_S,
        step_s=POLL_S,
        what="the camera and the map fetched again and again",
    )
    pictures = [u for u in one.urls if urlsplit(u).path in ("/api/camera.jpg", "/api/map.svg")]
    assert len(pictures) == len(set(pictures))  # each with its own query string
    one.shot("delivered")
    one.check()


def test_stop_is_latched_and_shown_in_both_languages_and_a_note_stays_text(visit, server):
    one = visit()
    one.pick_recipient("alvaro", "Álvaro Muñoz")
    one.page.fill("input[name=note]", PAYLOAD)
    one.page.click("#deliver [type=submit]")
    wait_until(lambda: one.row_where("note", PAYLOAD), PAGE_S, step_s=POLL_S, what="its row")
    job = one.row_where("note", PAYLOAD)
    assert server.jobs()[int(job)].note == PAYLOAD
    assert PAYLOAD in one.page.inner_text(f"#queue [data-id='{job}']")
    assert one.page.locator("#queue script, #queue img").count() == 0
    assert one.page.evaluate("typeof window.pwned") == "undefined"

    assert (
        one.page.evaluate("getComputedStyle(document.querySelector('#estop')).position") == "fixed"
    )
    one.page.click("#estop")
    wait_until(
        lambda: one.text("#robot-state") == "estop" and one.visible("#estop-banner"),
        PAGE_S,
        step_s=POLL_S,
        what="the robot's state estop and the banner",
    )
    assert "Emergency stop latched" in one.text("#estop-banner")
    one.shot("estop")

    spanish = visit("es-ES")
    assert spanish.page.evaluate("document.documentElement.lang") == "es"
    assert spanish.text("#deliver [type=submit]") == "Pedir envío"
    wait_until(
        lambda: spanish.visible("#estop-banner"), PAGE_S, step_s=POLL_S, what="the banner, es"
    )
    assert "Parada de emergencia activa" in spanish.text("#estop-banner")
    spanish.shot("estop-es")
    spanish.check()

    # the operator (the token file's) may resume
    assert one.visible("#resume") and one.visible("#homed")
    one.page.click("#resume")
    wait_until(
        lambda: not one.visible("#estop-banner") and one.text("#robot-state") != "estop",
        PAGE_S,
        step_s=POLL_S,
        what="the stop released",
    )
    assert one.page.evaluate("typeof window.pwned") == "undefined"
    one.check()


def test_staff_see_stop_but_not_the_operators_buttons(visit, server):
    create = ["token", "create", "--role", "staff", "--name", "Recepción", "--db", str(server.db)]
    made = subprocess.run(
        [sys.executable, "-m", "navigation.cli.entry", *create],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert made.returncode == 0, made.stderr
    created = re.search(r"token #\d+ \(staff[^)]*\): (\S+)", made.stdout)
    assert created, made.stdout
    staff = visit(url=f"{server.base}/?token={created[1]}")
    assert "Recepción" in staff.text("#me")
    assert staff.visible("#estop")
    assert not staff.visible("#resume") and not staff.visible("#homed")
    staff.shot("staff")
    staff.check()
