"""Benchmark: the HTTP API under load, the STOP's latency, the page's first load (issue 13).

One ``mailbot serve --sim`` process on loopback (``--listen 127.0.0.1:0``, its base captured to a
file by ``[base] capture``), in real time. Five figures, each with its bar and its reference:

1. The API under load during a trip: two deliveries to the far doors (a trip of about 85 s),
   and once the robot's ``state`` is ``trip``, for ``--seconds``: GET /api/robot with a staff
   token at 200 requests/s, open loop (sent on a fixed 5 ms schedule whatever the answers do,
   over 16 keep-alive connections, a request waiting for a free one in a FIFO; each latency
   runs from the scheduled send time, so a stall counts in every request it holds back), and
   20 clients (httpx) reading /api/events all the while. Bars: p99 <= 50 ms, no errors (an
   answer other than 200, or an exception). Reference: GET /api/health every 20 ms while the
   daemon is idle and nobody else asks; printed with the ratio, the client's lateness in
   sending (its share of the figure) and the CPU the client and the daemon used.
2. The event stream under that load: the ``robot`` events each of the 20 clients received in
   the load window. Bar: every client >= 0.8 x 2 Hz x ``--seconds``. Reference: the 2 Hz the
   daemon sends at.
3. The control loop during that trip: the deviation of each tick's period from ``[mission]
   tick_s`` (0.1 s) between ticks inside the load window (from its first send to its last
   answer), from the trip's ``summary.json`` track (t_s per tick, ms resolution, put on the
   clock by the job's ``running`` event). Bar: p99 <= 10 ms. Reference: the same trip's
   periods outside the window (before it and after it).
4. The page's first load in Chromium (Playwright, Debian's ``chromium``): logged in by the
   login URL, then ``/`` in a fresh context (the session cookie, an empty cache). Bytes: the
   navigation's and every resource's ``transferSize`` once the robot's state, the camera's
   first picture and the map are shown (the event stream, never finished, is not counted).
   Times from the navigation's start: DOMContentLoaded, the load event, and the moment the
   robot's state or the queue's first row is shown. Bars: <= 300 KB; load and shown <= 1 s.
5. STOP latency while the robot cruises (1 s into it): from ``t0 = time.monotonic()`` just
   before POST /api/robot/stop (``--stops`` times, resumed by the operator in between with a
   new delivery queued), and once from just before a mouse click on the page's ``#estop``, to
   the first ``Stop`` frame to the board in the capture. The capture stamps its records with
   the daemon's monotonic clock since it started, and its header holds that start in unix
   time: a record's unix time is ``start_unix_ns + stamp_ns``; t0 is put in unix time with
   this process's ``time.time() - time.monotonic()``, read at t0. The STOP found must be the
   one pressed: the base must have had no STOP for >= 0.5 s before t0 (the driver repeats STOP
   every 0.2 s at rest). Bar: max <= 150 ms. Reference: the POST's own answer; for the click,
   the time to the page's click event (the browser's clock).

And at the end SIGTERM: the daemon must exit 0.

    .venv/bin/python bench/api.py [--seconds 30] [--stops 10] [--fps 15]

Prints the machine and its load average, one line per figure with PASS or FAIL; exits 1 if a
bar fails. About 3 minutes.
"""

import argparse
import asyncio
import json
import os
import re
import shutil
import signal
import statistics
import struct
import subprocess
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import urlsplit

import httpx
import numpy as np

from mbase_driver.capture import MAGIC, TO_BOARD, read_capture
from mbase_driver.codec import FrameDecoder, Stop, decode_command
from mbase_driver.errors import CaptureError, CodecError
from navigation.daemon.tokens import TokenStore

RATE_INTERVAL_S = 0.005  # 200 requests/s
REFERENCE_INTERVAL_S = 0.020
REFERENCE_REQUESTS = 300
SSE_CLIENTS = 20
CONNECTIONS = 16  # the load's keep-alive connections
ANSWER_TIMEOUT_S = 10.0
CONNECT_S = 0.2  # the load's connections opened this long before its first send
ROBOT_HZ = 2.0
SSE_SHARE = 0.8
API_P99_BAR_MS = 50.0
JITTER_BAR_MS = 10.0
STOP_BAR_MS = 150.0
STOP_QUIET_S = 0.5
CRUISE_S = 1.0  # into the cruise before a STOP is pressed
PAGE_BYTES_BAR = 300_000
INTERACTIVE_BAR_S = 1.0
TICK_S = 0.1
TRIP = ("Sofía Peña", "Iñigo Ibáñez")  # the far doors: a trip of about 85 s
LOGIN = re.compile(r"login: (?P<url>(?P<base>http://[^/\s]+)/\?token=(?P<token>\S+))")

# in the page before its own scripts: when the robot's state or a queue row is first shown
SHOWN = """(() => {
    const shown = () => {
        const state = document.querySelector("#robot-state");
        return document.querySelector("#queue [data-id]") !== null
            || (state !== null && !["", "—"].includes(state.textContent.trim()));
    };
    new MutationObserver((_, observer) => {
        if (window.__shownMs === undefined && shown()) {
            window.__shownMs = performance.now();
            observer.disconnect();
        }
    }).observe(document, {subtree: true, childList: true, characterData: true});
})()"""
# when the page's STOP got its click, in unix milliseconds (the page's own clock)
CLICKED = """document.addEventListener("click", (event) => {
    if (event.target.closest("#estop")) {
        window.__clickedMs = performance.timeOrigin + performance.now();
    }
}, true)"""
SENT_B = """() => [...performance.getEntriesByType("navigation"),
                  ...performance.getEntriesByType("resource")]
                 .reduce((sum, entry) => sum + entry.transferSize, 0)"""
NAVIGATION = """() => { const n = performance.getEntriesByType("navigation")[0];
    return [n.domContentLoadedEventEnd, n.loadEventEnd,
            performance.getEntriesByType("resource").length]; }"""


class Daemon:
    """``mailbot --config CFG serve --sim`` on a free loopback port, its base captured."""

    def __init__(self, folder: Path, fps: float | None = None) -> None:
        self.folder = folder
        self.db = folder / "mailbot.db"
        self.log = folder / "serve.log"
        self.capture = folder / "base.mbcap"
        self.runs = folder / "trips"
        config = folder / "mailbot.toml"
        config.write_text(f"[base]\ncapture = {json.dumps(str(self.capture))}\n", "utf-8")
        env = {k: v for k, v in os.environ.items() if k not in ("MAILBOT_CONFIG", "NOTIFY_SOCKET")}
        argv = [sys.executable, "-m", "navigation.cli.entry", "--config", str(config), "serve"]
        argv += ["--sim", "--db", str(self.db), "--runs", str(self.runs)]
        argv += ["--listen", "127.0.0.1:0", "--token-file", str(folder / "operator.token")]
        argv += [] if fps is None else ["--fps", f"{fps:g}"]
        with self.log.open("wb") as out:
            self.proc = subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT, env=env)
        self.wait(lambda: LOGIN.search(self.text()), 60, "the daemon's login: line")
        login = LOGIN.search(self.text())
        self.login_url, self.url, self.operator = login["url"], login["base"], login["token"]
        with TokenStore.open(self.db) as store:
            _, self.staff = store.create("staff", "bench")

    def text(self) -> str:
        return self.log.read_text(encoding="utf-8", errors="replace")

    def wait(
        self, predicate: Callable[[], object], timeout_s: float, what: str, step_s: float = 0.02
    ) -> float:
        """Poll ``predicate`` every ``step_s`` until it is true; the seconds it took.

        Raises:
            SystemExit: the daemon ended, or ``what`` did not come within ``timeout_s``.
        """
        t = time.monotonic()
        while not predicate():
            if self.proc.poll() is not None:
                self.fail(f"the daemon ended ({self.proc.returncode}) waiting for {what}")
            if time.monotonic() - t > timeout_s:
                self.fail(f"{what} did not come within {timeout_s:g} s")
            time.sleep(step_s)
        return time.monotonic() - t

    def fail(self, why: str) -> None:
        tail = "\n".join(self.text().splitlines()[-30:])
        raise SystemExit(f"{why}; the daemon's last lines ({self.log}):\n{tail}")

    def cpu_s(self) -> float:
        """The daemon's CPU time so far (user and system, all its threads), seconds."""
        stat = Path(f"/proc/{self.proc.pid}/stat").read_text(encoding="ascii")
        fields = stat.rpartition(")")[2].split()  # after the command's name, which may hold " "
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")

    def client(self, token: str) -> httpx.Client:
        return httpx.Client(base_url=self.url, headers=_bearer(token), timeout=10)

    def terminate(self) -> tuple[float, int]:
        """SIGTERM: the seconds to the exit, and its code (-9: killed after 30 s)."""
        t = time.monotonic()
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10)
        return time.monotonic() - t, self.proc.returncode


def _bearer(token: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {token}"}


@dataclass
class Latencies:
    """An open-loop run: each answer's latency from its scheduled send, and what failed."""

    latency_ms: list[float] = field(default_factory=list)
    send_lag_ms: list[float] = field(default_factory=list)  # the client's own lateness
    errors: Counter = field(default_factory=Counter)
    wall_s: float = 0.0  # from the first scheduled send to the last answer
    cpu_s: float = 0.0  # this process's CPU time over the run
    daemon_cpu_s: float = 0.0  # the daemon's, likewise

    def p(self, q: float) -> float:
        return float(np.percentile(self.latency_ms, q)) if self.latency_ms else float("inf")


async def _answer(reader: asyncio.StreamReader) -> tuple[int, bool]:
    """Read one HTTP/1.1 answer: its status, and whether the server closes the connection."""
    head = await reader.readuntil(b"\r\n\r\n")
    lines = head.split(b"\r\n")
    status = int(lines[0].split(b" ", 2)[1])
    headers = {}
    for line in lines[1:]:
        name, _, value = line.partition(b":")
        headers[name.strip().lower()] = value.strip()
    if b"content-length" not in headers:
        raise ValueError("an answer without Content-Length")
    await reader.readexactly(int(headers[b"content-length"]))
    return status, headers.get(b"connection", b"").lower() == b"close"


async def _connection(
    address: tuple[str, int], request: bytes, todo: asyncio.Queue, out: Latencies
) -> None:
    """One keep-alive connection taking scheduled requests off ``todo`` until None."""
    reader, writer = await asyncio.open_connection(*address)
    while (scheduled := await todo.get()) is not None:
        try:
            if writer is None:
                reader, writer = await asyncio.open_connection(*address)
            writer.write(request)
            status, close = await asyncio.wait_for(_answer(reader), ANSWER_TIMEOUT_S)
        except (OSError, EOFError, ValueError, TimeoutError, asyncio.LimitOverrunError) as err:
            out.errors[type(err).__name__] += 1
            if writer is not None:
                writer.close()
            writer = None
            continue
        out.latency_ms.append((time.monotonic() - scheduled) * 1000.0)
        if status != 200:
            out.errors[f"HTTP {status}"] += 1
        if close:
            writer.close()
            writer = None
    if writer is not None:
        writer.close()


async def open_loop(
    url: str, path: str, token: str | None, interval_s: float, n: int, start: float
) -> Latencies:
    """GET ``path`` ``n`` times every ``interval_s`` from ``start`` (monotonic seconds; the
    connections are opened before it), whatever the answers do.

    A lean HTTP/1.1 client on :data:`CONNECTIONS` keep-alive connections (httpx costs about
    2.5 ms of CPU a request here, half a core at 200/s on a machine the daemon shares): a
    request waits for a free connection in a FIFO, and that wait counts in its latency.
    """
    host, port = urlsplit(url).hostname, urlsplit(url).port
    auth = "" if token is None else f"Authorization: Bearer {token}\r\n"
    request = f"GET {path} HTTP/1.1\r\nHost: {host}:{port}\r\n{auth}\r\n".encode()
    out = Latencies()
    todo: asyncio.Queue = asyncio.Queue()
    cpu0 = time.process_time()
    workers = [
        asyncio.create_task(_connection((host, port), request, todo, out))
        for _ in range(CONNECTIONS)
    ]
    for i in range(n):
        scheduled = start + i * interval_s
        await asyncio.sleep(max(0.0, scheduled - time.monotonic()))
        out.send_lag_ms.append((time.monotonic() - scheduled) * 1000.0)
        todo.put_nowait(scheduled)
    for _ in workers:
        todo.put_nowait(None)
    await asyncio.gather(*workers)
    out.wall_s = time.monotonic() - start
    out.cpu_s = time.process_time() - cpu0
    return out


async def read_events(
    url: str, token: str, window: tuple[float, float], done: asyncio.Event
) -> list[float]:
    """One client of /api/events until ``done``: the arrival times (monotonic seconds) of its
    ``robot`` events inside ``window`` (start, end)."""
    arrivals: list[float] = []
    async with (
        httpx.AsyncClient(base_url=url, headers=_bearer(token), timeout=10) as client,
        client.stream("GET", "/api/events") as stream,
    ):
        kind = None
        async for line in stream.aiter_lines():  # a robot event every 0.5 s: done is seen
            if done.is_set():
                break
            if line.startswith("event: "):
                kind = line[7:]
            elif line.startswith("data: ") and kind == "robot":
                now = time.monotonic()
                if window[0] <= now <= window[1]:
                    arrivals.append(now)
    return arrivals


async def under_load(daemon: Daemon, seconds: float) -> tuple[Latencies, list[list[float]], tuple]:
    """The event stream's clients, connected first, then the open-loop load for ``seconds``.

    Returns:
        The load's latencies, each client's robot events in the window, and the window in
        unix seconds (start, end).
    """
    done = asyncio.Event()
    start = time.monotonic() + 1.0  # the streams up and their first events in by then
    readers = [
        asyncio.create_task(read_events(daemon.url, daemon.staff, (start, start + seconds), done))
        for _ in range(SSE_CLIENTS)
    ]
    await asyncio.sleep(start - CONNECT_S - time.monotonic())
    n = round(seconds / RATE_INTERVAL_S)
    cpu0 = daemon.cpu_s()
    load = await open_loop(daemon.url, "/api/robot", daemon.staff, RATE_INTERVAL_S, n, start)
    load.daemon_cpu_s = daemon.cpu_s() - cpu0
    done.set()
    events = await asyncio.gather(*readers)
    unix_s = time.time() - time.monotonic()
    return load, events, (unix_s + start, unix_s + start + load.wall_s)


async def reference(daemon: Daemon) -> Latencies:
    cpu0 = daemon.cpu_s()
    start = time.monotonic() + CONNECT_S
    out = await open_loop(
        daemon.url, "/api/health", None, REFERENCE_INTERVAL_S, REFERENCE_REQUESTS, start
    )
    out.daemon_cpu_s = daemon.cpu_s() - cpu0
    return out


def trip_jitter(
    daemon: Daemon, jobs: list[int], window_unix: tuple
) -> tuple[np.ndarray, np.ndarray]:
    """The tick period's deviation (ms) between ticks inside the window, and between ticks
    outside it (before or after) in the same trip."""
    with daemon.client(daemon.operator) as op:
        daemon.wait(
            lambda: (
                all(
                    op.get(f"/api/deliveries/{j}").json()["state"] not in ("queued", "running")
                    for j in jobs
                )
                and op.get("/api/robot").json()["state"] == "idle"
            ),
            240,
            "the load's trip over and the robot idle",
        )
        events = op.get(f"/api/deliveries/{jobs[0]}").json()["events"]
        run = Path(op.get(f"/api/deliveries/{jobs[0]}").json()["run"])
    started = next(e["at"] for e in events if e["state"] == "running")
    daemon.wait(lambda: (run / "summary.json").exists(), 30, f"{run}/summary.json")
    summary = json.loads((run / "summary.json").read_text(encoding="utf-8"))
    t = started + np.array([point["t_s"] for point in summary["track"]])
    side = np.where(t < window_unix[0], -1, np.where(t > window_unix[1], 1, 0))
    deviation_ms = np.abs(np.diff(t) - TICK_S) * 1000.0
    same = side[1:] == side[:-1]
    return deviation_ms[same & (side[1:] == 0)], deviation_ms[same & (side[1:] != 0)]


def first_load(browser, daemon: Daemon) -> dict:
    """The page's first load in a fresh context holding only the session cookie."""
    login = browser.new_context()
    login.new_page().goto(daemon.login_url)
    cookies = login.cookies()
    login.close()
    context = browser.new_context(viewport={"width": 1280, "height": 900})
    try:
        context.add_cookies(cookies)
        page = context.new_page()
        page.add_init_script(SHOWN)
        page.goto(f"{daemon.url}/", wait_until="load")
        page.wait_for_function("() => window.__shownMs !== undefined", timeout=15_000)
        page.wait_for_function(
            "() => document.querySelector('#camera').naturalWidth > 0"
            " && document.querySelector('#map').naturalWidth > 0",
            timeout=15_000,
        )
        dcl_ms, load_ms, resources = page.evaluate(NAVIGATION)
        return {
            "sent_b": page.evaluate(SENT_B),
            "requests": resources + 1,
            "dcl_s": dcl_ms / 1000.0,
            "load_s": load_ms / 1000.0,
            "shown_s": page.evaluate("window.__shownMs") / 1000.0,
        }
    finally:
        context.close()


@dataclass(frozen=True)
class Press:
    """One STOP pressed: t0 (monotonic and unix seconds), and the POST's round trip or, for
    the page, when its click event came (unix seconds, the browser's clock)."""

    t0_s: float
    t0_unix_s: float
    round_trip_s: float | None = None
    clicked_unix_s: float | None = None


def cruising(daemon: Daemon, staff: httpx.Client, op: httpx.Client, recipient: str) -> None:
    """A new delivery queued, the STOP released, and the robot on its way (CRUISING)."""
    daemon.wait(
        lambda: not staff.get("/api/deliveries?state=running").json(),
        30,
        "the stopped trip's deliveries put back",
    )
    staff.post("/api/deliveries", json={"recipient": recipient}).raise_for_status()
    op.post("/api/robot/resume").raise_for_status()
    daemon.wait(
        lambda: staff.get("/api/robot").json()["mission_state"] == "CRUISING", 90, "CRUISING"
    )
    time.sleep(CRUISE_S)  # under way: the STOPs the driver repeats at rest are long past
    if staff.get("/api/robot").json()["mission_state"] != "CRUISING":
        daemon.fail(f"the robot stopped cruising within {CRUISE_S:g} s")


def press_now() -> tuple[float, float]:
    """t0 of a press: monotonic seconds, and the same instant in unix seconds."""
    t0 = time.monotonic()
    return t0, t0 + (time.time() - time.monotonic())


def stops_by_api(daemon: Daemon, n: int) -> list[Press]:
    """POST /api/robot/stop ``n`` times, each while the robot cruises."""
    presses = []
    with daemon.client(daemon.staff) as staff, daemon.client(daemon.operator) as op:
        for i in range(n):
            cruising(daemon, staff, op, TRIP[i % 2])
            t0, t0_unix = press_now()
            got = staff.post("/api/robot/stop")
            presses.append(Press(t0, t0_unix, round_trip_s=time.monotonic() - t0))
            if got.json() != {"estop": True}:
                daemon.fail(f"POST /api/robot/stop answered {got.status_code} {got.text}")
            daemon.wait(lambda: staff.get("/api/robot").json()["state"] == "estop", 10, "estop")
    return presses


def stop_by_page(browser, daemon: Daemon) -> Press:
    """The page's STOP clicked while the robot cruises (t0 just before the click)."""
    context = browser.new_context(viewport={"width": 1280, "height": 900})
    try:
        page = context.new_page()
        page.add_init_script(CLICKED)
        page.goto(daemon.login_url)
        with daemon.client(daemon.staff) as staff, daemon.client(daemon.operator) as op:
            cruising(daemon, staff, op, TRIP[0])
            # a click of the mouse at the button (fixed in the corner) as a person's is: not
            # Playwright's page.click, whose checks (visible, stable, not covered) are several
            # round trips to the browser, about 130 ms on a loaded machine, before it clicks
            box = page.locator("#estop").bounding_box()
            x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
            t0, t0_unix = press_now()
            page.mouse.click(x, y)
            daemon.wait(lambda: staff.get("/api/robot").json()["state"] == "estop", 10, "estop")
        clicked_ms = page.evaluate("window.__clickedMs ?? null")
        if clicked_ms is None:
            daemon.fail(f"the click at ({x:.0f}, {y:.0f}) did not reach #estop")
        return Press(t0, t0_unix, clicked_unix_s=clicked_ms / 1000.0)
    finally:
        context.close()


def stops_unix_s(capture: Path) -> np.ndarray:
    """The unix times of the Stop frames to the board in a capture the daemon is still writing
    (its last record may be cut short: the records before it are whole)."""
    (start_unix_ns,) = struct.unpack_from("<q", capture.read_bytes(), len(MAGIC))
    decoder = FrameDecoder()
    stops = []
    records = read_capture(capture)
    while True:
        try:
            record = next(records)
        except (StopIteration, CaptureError):
            break
        if record.direction != TO_BOARD:
            continue
        for payload in decoder.feed(record.data):
            try:
                command = decode_command(payload)
            except CodecError:
                continue  # not a Stop, whatever it is
            if isinstance(command, Stop):
                stops.append(start_unix_ns / 1e9 + record.stamp_s)
    return np.array(stops)


def stop_latencies(daemon: Daemon, presses: list[Press]) -> tuple[list[float], float]:
    """Each press's time to the first Stop frame to the board after it (s), and the shortest
    quiet time before a press (s: since the last Stop before it). Waits for the capture's
    buffered records to reach the file."""
    daemon.wait(
        lambda: (stops_unix_s(daemon.capture) >= presses[-1].t0_unix_s).any(),
        60,
        "the last STOP in the capture file",
        step_s=0.5,
    )
    stops = stops_unix_s(daemon.capture)
    latencies, quiet = [], float("inf")
    for press in presses:
        after = stops[stops >= press.t0_unix_s]
        before = stops[stops < press.t0_unix_s]
        latencies.append(float(after[0] - press.t0_unix_s) if len(after) else float("inf"))
        if len(before):
            quiet = min(quiet, press.t0_unix_s - float(before[-1]))
    return latencies, quiet


def verdict(ok: bool) -> str:
    return "PASS" if ok else "FAIL"


def _core(cpu_s: float, wall_s: float) -> str:
    return f"{100 * cpu_s / wall_s:.0f} %"


def _kinds(errors: Counter) -> str:
    return f" ({', '.join(f'{k} x{v}' for k, v in errors.most_common())})" if errors else ""


def print_load(load: Latencies, ref: Latencies, seconds: float) -> bool:
    n, errors = len(load.send_lag_ms), sum(load.errors.values())
    p99, ref_p99 = load.p(99), ref.p(99)
    ok = p99 <= API_P99_BAR_MS and errors == 0
    print(
        f"GET /api/robot at {1 / RATE_INTERVAL_S:.0f}/s open loop for {seconds:g} s during a "
        f"trip, {SSE_CLIENTS} event streams open: {n} requests, median {load.p(50):.1f} ms, p99 "
        f"{p99:.1f} ms, max {max(load.latency_ms, default=float('inf')):.1f} ms, {errors} "
        f"errors{_kinds(load.errors)}, the last answer {load.wall_s:.1f} s after the first send "
        f"(the client: send lag p99 {np.percentile(load.send_lag_ms, 99):.1f} ms, its process "
        f"{_core(load.cpu_s, load.wall_s)} of a core; the daemon "
        f"{_core(load.daemon_cpu_s, load.wall_s)}); idle GET /api/health every "
        f"{REFERENCE_INTERVAL_S * 1000:.0f} ms: median {ref.p(50):.1f} ms, p99 {ref_p99:.1f} ms "
        f"(the daemon {_core(ref.daemon_cpu_s, ref.wall_s)}) (ratio {p99 / ref_p99:.1f}x)  "
        f"(bar p99 <= {API_P99_BAR_MS:g} ms, no errors: {verdict(ok)})"
    )
    return ok


def print_events(events: list[list[float]], seconds: float) -> bool:
    counts = [len(arrivals) for arrivals in events]
    gaps = [float(np.diff(a).max()) for a in events if len(a) > 1]
    need = SSE_SHARE * ROBOT_HZ * seconds
    ok = min(counts) >= need
    print(
        f"event streams: robot events per client in the {seconds:g} s: min {min(counts)}, "
        f"median {statistics.median(counts):.0f}, max {max(counts)} ({ROBOT_HZ:g} Hz sent: "
        f"{ROBOT_HZ * seconds:.0f}); longest gap {max(gaps, default=float('inf')):.2f} s  (bar "
        f"every client >= {need:.0f}: {verdict(ok)})"
    )
    return ok


def print_jitter(inside: np.ndarray, outside: np.ndarray) -> bool:
    p99 = float(np.percentile(inside, 99))
    ok = p99 <= JITTER_BAR_MS
    ref = float(np.percentile(outside, 99)) if len(outside) else float("nan")
    print(
        f"control-loop period deviation over the {len(inside)} tick periods under that load "
        f"(to its last answer): median {np.median(inside):.1f} ms, p99 {p99:.1f} ms, max "
        f"{inside.max():.1f} ms; the same trip's {len(outside)} periods outside it: p99 "
        f"{ref:.1f} ms (ratio {p99 / max(ref, 1.0):.1f}x)  (bar p99 <= {JITTER_BAR_MS:g} ms: "
        f"{verdict(ok)})"
    )
    return ok


def print_page(page: dict) -> bool:
    ok = (
        page["sent_b"] <= PAGE_BYTES_BAR
        and max(page["load_s"], page["shown_s"]) <= INTERACTIVE_BAR_S
    )
    print(
        f"the page's first load in Chromium: {page['sent_b'] / 1000:.0f} KB in "
        f"{page['requests']} requests (with the first camera picture and map); DOMContentLoaded "
        f"{page['dcl_s'] * 1000:.0f} ms, load {page['load_s'] * 1000:.0f} ms, robot state shown "
        f"{page['shown_s'] * 1000:.0f} ms  (bar <= {PAGE_BYTES_BAR / 1000:.0f} KB, load and "
        f"shown <= {INTERACTIVE_BAR_S:g} s: {verdict(ok)})"
    )
    return ok


def print_stops(latencies: list[float], quiet_s: float, presses: list[Press]) -> bool:
    by_api_ms = np.array(latencies[:-1]) * 1000.0
    by_page_ms = latencies[-1] * 1000.0
    click_ms = (presses[-1].clicked_unix_s - presses[-1].t0_unix_s) * 1000.0
    answer_ms = np.array([p.round_trip_s for p in presses[:-1]]) * 1000.0
    ok = max(by_api_ms.max(), by_page_ms) <= STOP_BAR_MS and quiet_s >= STOP_QUIET_S
    print(
        f"STOP pressed while cruising to the first Stop frame to the board: POST "
        f"/api/robot/stop x{len(by_api_ms)}: median {np.median(by_api_ms):.1f} ms, max "
        f"{by_api_ms.max():.1f} ms (its answer: median {np.median(answer_ms):.1f} ms, max "
        f"{answer_ms.max():.1f} ms); the page's #estop clicked: {by_page_ms:.1f} ms (from t0 to "
        f"the page's click event {click_ms:.1f} ms, then {by_page_ms - click_ms:.1f} ms); the last "
        f"Stop before a press >= {quiet_s:.1f} s before it  (bar max <= {STOP_BAR_MS:g} ms: "
        f"{verdict(ok)})"
    )
    return ok


def run(daemon: Daemon, seconds: float, stops: int) -> list[bool]:
    """Every figure but the last SIGTERM's, printed as it comes; a verdict for each."""
    from playwright.sync_api import sync_playwright

    ref = asyncio.run(reference(daemon))
    with daemon.client(daemon.staff) as staff:
        jobs = [
            staff.post("/api/deliveries", json={"recipient": name}).json()["id"] for name in TRIP
        ]
        daemon.wait(lambda: staff.get("/api/robot").json()["state"] == "trip", 60, "the trip")
    load, events, window = asyncio.run(under_load(daemon, seconds))
    oks = [print_load(load, ref, seconds), print_events(events, seconds)]
    oks.append(print_jitter(*trip_jitter(daemon, jobs, window)))
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(
            executable_path=shutil.which("chromium"), args=["--no-sandbox"]
        )
        try:
            oks.append(print_page(first_load(browser, daemon)))
            presses = stops_by_api(daemon, stops)
            presses.append(stop_by_page(browser, daemon))
        finally:
            browser.close()
    oks.append(print_stops(*stop_latencies(daemon, presses), presses))
    return oks


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=30.0, help="the load's length")
    parser.add_argument("--stops", type=int, default=10, help="STOPs pressed through the API")
    parser.add_argument(
        "--fps",
        type=float,
        help="the simulated camera's frames per second (default: the daemon's, 15); rendering "
        "them is most of an idle daemon's CPU",
    )
    args = parser.parse_args()
    if shutil.which("chromium") is None:
        raise SystemExit("needs Debian's Chromium for the page's figures: apt-get install chromium")
    camera = "the daemon's default" if args.fps is None else f"{args.fps:g}"
    print(
        f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at start; "
        f"simulated camera frames/s: {camera}"
    )
    with tempfile.TemporaryDirectory(prefix="mailbot-bench-api-") as tmp:
        daemon = Daemon(Path(tmp), args.fps)
        try:
            oks = run(daemon, args.seconds, args.stops)
        finally:
            exit_s, code = daemon.terminate()
        ok = code == 0
        print(f"SIGTERM at the end: exit {code} after {exit_s:.2f} s  (exit 0: {verdict(ok)})")
    print(f"load average {os.getloadavg()[0]:.2f} at the end")
    return 0 if ok and all(oks) else 1


if __name__ == "__main__":
    sys.exit(main())
