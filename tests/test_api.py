"""The daemon's HTTP API against the running daemon: ``mailbot serve --sim`` as a process, real
uvicorn on a free loopback port, httpx as the client. Every endpoint, every role; missing,
wrong and revoked tokens; bad bodies; the login cookie; the event stream; a delivery end to
end and the emergency stop."""

import json
import re
import ssl
import subprocess
import sys
from pathlib import Path

import cv2
import httpx
import numpy as np
import pytest
from waiting import wait_until

from navigation.api.app import Tls, check_tls, exposure_warning
from navigation.daemon.tokens import TokenStore
from navigation.errors import UsageError

LOGIN = re.compile(r"login: (https?://[^/]+)/\?token=(\S+)")
PROTECTED = [
    ("GET", "/api/me"),
    ("GET", "/api/robot"),
    ("POST", "/api/robot/stop"),
    ("POST", "/api/robot/resume"),
    ("POST", "/api/robot/homed"),
    ("GET", "/api/directory"),
    ("POST", "/api/deliveries"),
    ("GET", "/api/deliveries"),
    ("GET", "/api/deliveries/1"),
    ("POST", "/api/deliveries/1/cancel"),
    ("GET", "/api/events"),
    ("GET", "/api/camera.jpg"),
    ("GET", "/api/map.svg"),
    ("GET", "/openapi.json"),
    ("GET", "/docs"),
]


class Served:
    """A daemon with its API: the base URL, the operator's token and two staff tokens."""

    def __init__(self, tmp: Path, *extra: str) -> None:
        self.db = tmp / "mailbot.db"
        self.log = tmp / "serve.log"
        args = ["serve", "--sim", "--db", str(self.db), "--runs", str(tmp / "trips")]
        args += ["--listen", "127.0.0.1:0", "--token-file", str(tmp / "token"), *extra]
        with self.log.open("wb") as out:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "navigation.cli.entry", *args],
                stdout=out,
                stderr=subprocess.STDOUT,
            )
        wait_until(lambda: LOGIN.search(self.text()) or self.proc.poll() is not None, 60)
        found = LOGIN.search(self.text())
        assert found, self.text()
        self.url, self.token = found.group(1), found.group(2)
        with TokenStore.open(self.db) as store:
            _, self.staff = store.create("staff", "Recepción")
            _, self.other = store.create("staff", "Conserjería")
            revoked, self.revoked = store.create("staff", "gone")
            store.revoke(revoked.id)

    def text(self) -> str:
        return self.log.read_text(encoding="utf-8", errors="replace")

    def client(self, token: str | None = None, verify: object = True) -> httpx.Client:
        headers = {} if token is None else {"Authorization": f"Bearer {token}"}
        return httpx.Client(base_url=self.url, headers=headers, timeout=10, verify=verify)

    def close(self) -> None:
        self.proc.terminate()
        self.proc.wait(20)


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    # a slow camera: this daemon never drives, and its renderer would take a core from the rest
    daemon = Served(tmp_path_factory.mktemp("api"), "--fps", "2")
    with daemon.client(daemon.token) as op:  # no trips here: the STOP is latched
        assert op.post("/api/robot/stop").json() == {"estop": True}
    yield daemon
    daemon.close()


def test_health_needs_no_token_and_says_nothing_private(served):
    with served.client() as anon:
        got = anon.get("/api/health")
    assert got.status_code == 200 and got.json() == {"status": "ok"}


@pytest.mark.parametrize(("method", "path"), PROTECTED)
@pytest.mark.parametrize("who", ["nobody", "wrong", "revoked"])
def test_every_endpoint_but_health_refuses_without_a_valid_token(served, method, path, who):
    token = {"nobody": None, "wrong": "x" * 43, "revoked": served.revoked}[who]
    with served.client(token) as client:
        got = client.request(method, path, json={"recipient": "María Núñez"})
    assert got.status_code == 401
    assert set(got.json()) == {"error", "detail"}


@pytest.mark.parametrize(
    ("method", "path"),
    [("POST", "/api/robot/resume"), ("POST", "/api/robot/homed"), ("GET", "/docs")],
)
def test_staff_may_not_do_the_operators_part(served, method, path):
    with served.client(served.staff) as staff:
        got = staff.request(method, path)
    assert got.status_code == 403 and got.json()["error"] == "operators only"


def test_who_am_i(served):
    with served.client(served.staff) as staff, served.client(served.token) as op:
        assert staff.get("/api/me").json() == {"role": "staff", "name": "Recepción"}
        assert op.get("/api/me").json() == {"role": "operator", "name": "operator"}
        assert op.get("/docs").status_code == 200
        assert "/api/deliveries" in op.get("/openapi.json").json()["paths"]


def test_the_robot_and_the_directory(served):
    with served.client(served.staff) as staff:
        robot = staff.get("/api/robot").json()
        directory = staff.get("/api/directory").json()
    assert robot["state"] == "estop" and robot["estop"] is True
    assert robot["battery_v"] > 11.5 and robot["link"]["link_up"] is True
    assert robot["camera"]["fps"] > 0
    assert {"name": "María Núñez", "title": "Ing.", "room": "2.02", "door": "R2"} in directory


def test_a_delivery_requested_listed_shown_and_cancelled_by_its_requester(served):
    with served.client(served.staff) as staff, served.client(served.other) as other:
        got = staff.post("/api/deliveries", json={"recipient": "maria nunez", "note": "2 sobres"})
        assert got.status_code == 201
        job = got.json()
        assert (job["recipient"], job["state"], job["note"]) == (
            "María Núñez",
            "queued",
            "2 sobres",
        )
        assert job["id"] in [j["id"] for j in staff.get("/api/deliveries?state=queued").json()]
        shown = staff.get(f"/api/deliveries/{job['id']}").json()
        assert [e["state"] for e in shown["events"]] == ["queued"]
        refused = other.post(f"/api/deliveries/{job['id']}/cancel")
        assert refused.status_code == 403
        cancelled = staff.post(f"/api/deliveries/{job['id']}/cancel")
        assert cancelled.status_code == 200 and cancelled.json()["state"] == "cancelled"
        again = staff.post(f"/api/deliveries/{job['id']}/cancel")
        assert again.status_code == 409
        assert staff.get("/api/deliveries/99999").status_code == 404


def test_an_unknown_recipient_is_refused_with_the_closest_names(served):
    with served.client(served.staff) as staff:
        got = staff.post("/api/deliveries", json={"recipient": "Maria Nunes"})
    assert got.status_code == 422
    assert "María Núñez" in got.json()["detail"]["closest"]


@pytest.mark.parametrize(
    "body",
    [
        {},
        {"recipient": ""},
        {"recipient": 5},
        {"recipient": "x" * 300},
        {"recipient": "A", "note": []},
    ],
)
def test_bad_bodies_are_422(served, body):
    with served.client(served.staff) as staff:
        got = staff.post("/api/deliveries", json=body)
    assert got.status_code == 422 and got.json()["error"] == "bad request"


def test_bad_queries_and_ids(served):
    with served.client(served.staff) as staff:
        assert staff.get("/api/deliveries?state=lost").status_code == 422
        assert staff.get("/api/deliveries/abc").status_code == 422


def test_the_login_url_sets_a_strict_cookie_and_leaves_the_address(served):
    with served.client() as browser:
        got = browser.get(f"/?token={served.token}", follow_redirects=False)
        assert got.status_code == 303 and got.headers["location"] == "/"
        cookie = got.headers["set-cookie"]
        assert "HttpOnly" in cookie and "SameSite=strict" in cookie.replace("Strict", "strict")
        assert browser.get("/api/me").json()["role"] == "operator"  # the cookie now
        assert browser.get("/?token=nope", follow_redirects=False).status_code == 401


def test_every_response_has_the_strict_policy_and_the_page_speaks_spanish(served):
    with served.client() as browser:
        page = browser.get("/", headers={"Accept-Language": "es-ES,es;q=0.9,en;q=0.8"})
        english = browser.get("/", headers={"Accept-Language": "en-GB,en;q=0.9,es;q=0.3"})
        for got in (page, english, browser.get("/api/health"), browser.get("/api/robot")):
            assert "script-src 'self'" in got.headers["content-security-policy"]
    assert '<html lang="es">' in page.text and '<html lang="en">' in english.text


def test_the_camera_and_the_map(served):
    with served.client(served.staff) as staff:
        jpg = staff.get("/api/camera.jpg")
        svg = staff.get("/api/map.svg")
    image = cv2.imdecode(np.frombuffer(jpg.content, np.uint8), cv2.IMREAD_COLOR)
    assert jpg.headers["content-type"] == "image/jpeg" and image.shape == (480, 640, 3)
    assert svg.headers["content-type"].startswith("image/svg+xml")
    assert svg.text.startswith("<svg") and ">R2<" in svg.text


def test_the_event_stream_sends_the_robot_and_job_changes(served):
    seen: list[tuple[str, dict]] = []
    with served.client(served.staff) as staff, staff.stream("GET", "/api/events") as stream:
        assert stream.headers["content-type"].startswith("text/event-stream")
        kind = None
        added = False
        for line in stream.iter_lines():
            if line.startswith("event: "):
                kind = line[7:]
            elif line.startswith("data: "):
                seen.append((kind, json.loads(line[6:])))
                if not added:  # once the stream runs, a job changes
                    added = True
                    staff.post("/api/deliveries", json={"recipient": "Sofía Peña"})
            if any(k == "job" for k, _ in seen) and any(k == "robot" for k, _ in seen):
                break
    job = next(d for k, d in seen if k == "job")
    assert job["recipient"] == "Sofía Peña" and job["state"] == "queued"


def test_a_delivery_end_to_end_and_the_stop_from_the_api(tmp_path):
    daemon = Served(tmp_path)
    try:
        with daemon.client(daemon.staff) as staff, daemon.client(daemon.token) as op:
            job = staff.post("/api/deliveries", json={"recipient": "Álvaro Muñoz"}).json()
            wait_until(
                lambda: staff.get(f"/api/deliveries/{job['id']}").json()["state"] == "delivered",
                300,
                what="the delivery",
            )
            second = staff.post("/api/deliveries", json={"recipient": "Sofía Peña"}).json()
            wait_until(lambda: staff.get("/api/robot").json()["mission_state"] == "CRUISING", 120)
            assert staff.post("/api/robot/stop").json() == {"estop": True}
            wait_until(lambda: staff.get("/api/robot").json()["state"] == "estop", 10)
            wait_until(
                lambda: staff.get(f"/api/deliveries/{second['id']}").json()["state"] == "queued",
                10,
                what="the stopped trip's delivery put back",
            )
            assert op.post("/api/robot/resume").json() == {"estop": False}
    finally:
        daemon.close()


def make_certificate(folder: Path, name: str = "server") -> tuple[Path, Path]:
    """A self-signed certificate for 127.0.0.1 and its key, made by openssl."""
    cert, key = folder / f"{name}.pem", folder / f"{name}.key"
    subprocess.run(
        [
            *("openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "2"),
            *("-subj", "/CN=127.0.0.1", "-addext", "subjectAltName=IP:127.0.0.1"),
            *("-keyout", str(key), "-out", str(cert)),
        ],
        check=True,
        capture_output=True,
    )
    return cert, key


def test_tls_is_a_certificate_and_its_own_key(tmp_path):
    cert, key = make_certificate(tmp_path)
    _, other_key = make_certificate(tmp_path, "other")
    assert check_tls(None, None) is None
    assert check_tls(cert, key) == Tls(cert, key)
    with pytest.raises(UsageError, match="--tls-cert without --tls-key"):
        check_tls(cert, None)
    with pytest.raises(UsageError, match="--tls-key without --tls-cert"):
        check_tls(None, key)
    with pytest.raises(UsageError, match=f"--tls-cert {tmp_path / 'nope.pem'}: no such file"):
        check_tls(tmp_path / "nope.pem", key)
    with pytest.raises(UsageError, match="not a PEM certificate and its private key"):
        check_tls(cert, other_key)
    with pytest.raises(UsageError, match="not a PEM certificate and its private key"):
        check_tls(key, key)


@pytest.mark.parametrize(
    ("listen", "host", "tls", "warned"),
    [
        ("127.0.0.1:8080", "127.0.0.1", False, False),
        ("[::1]:8080", "::1", False, False),
        ("localhost:8080", "localhost", False, False),
        ("0.0.0.0:8080", "0.0.0.0", False, True),
        ("192.168.1.20:80", "192.168.1.20", False, True),
        ("0.0.0.0:8443", "0.0.0.0", True, False),
    ],
)
def test_plain_http_beyond_this_machine_is_warned_of(listen, host, tls, warned):
    warning = exposure_warning(listen, host, tls)
    assert (warning is not None) == warned
    if warned:
        assert f"--listen {listen}" in warning and "--tls-cert" in warning


def test_the_daemon_serves_https_with_its_certificate_and_a_secure_cookie(tmp_path):
    cert, key = make_certificate(tmp_path)
    daemon = Served(tmp_path, "--fps", "2", "--tls-cert", str(cert), "--tls-key", str(key))
    try:
        assert daemon.url.startswith("https://127.0.0.1:")
        trusted = ssl.create_default_context(cafile=str(cert))
        with daemon.client(verify=trusted) as browser:
            assert browser.get("/api/health").json()["status"] in ("ok", "degraded")
            got = browser.get(f"/?token={daemon.token}", follow_redirects=False)
            assert got.status_code == 303 and "Secure" in got.headers["set-cookie"]
        with daemon.client() as stranger, pytest.raises(httpx.ConnectError):
            stranger.get("/api/health")  # a certificate nobody vouches for: refused
        assert "plain HTTP" not in daemon.text()
    finally:
        daemon.close()
