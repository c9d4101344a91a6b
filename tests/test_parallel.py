"""Tests of navigation.parallel's local processes: results in order, and worker processes that
end with the run, however it ends (a job's error, SIGTERM, Ctrl-C at the terminal, kill -9 to
the parent); the last also through `mailbot eval doorplates`, end to end. On a Dask cluster:
tests/test_cluster.py."""

import json
import multiprocessing
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from waiting import wait_until

from navigation.errors import DatasetError
from navigation.parallel import run_all

MAILBOT = str(Path(sys.executable).parent / "mailbot")
# a run of jobs that last a minute on two workers, in a process of its own; "unwind" turns
# SIGTERM into an exception (as the CLI does) and leaves the death signal out, so that only
# run_all's tear-down can end the workers
RUN = """
import signal, sys, time
import navigation.parallel as parallel

if sys.argv[1] == "unwind":
    parallel._die_with_parent = lambda: False

    def on_term(signum, frame):
        raise SystemExit(128 + signum)

    signal.signal(signal.SIGTERM, on_term)
parallel.run_all(time.sleep, [60.0] * 4, workers=2)
"""
GONE_S = 10.0  # the bound for workers to be gone; they go in milliseconds


def _children(pid: int) -> list[int]:
    """Processes whose parent is ``pid`` (from /proc)."""
    kids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            stat = _stat(int(entry.name))
            if stat is not None and int(stat[1]) == pid:
                kids.append(int(entry.name))
    return kids


def _stat(pid: int) -> list[str] | None:
    """Fields of /proc/PID/stat after the name: state, ppid, ...; None when it is gone."""
    try:
        data = Path(f"/proc/{pid}/stat").read_bytes()  # the name may be any bytes
    except OSError:
        return None
    return data.rsplit(b")", 1)[1].decode("ascii").split()


def _alive(pid: int) -> bool:
    stat = _stat(pid)
    return stat is not None and stat[0] != "Z"  # a zombie has ended, unreaped


def _workers_of(proc: subprocess.Popen, n: int) -> list[int]:
    """The ``n`` workers of a run in ``proc``, once it has made them."""
    found: list[int] = []

    def made() -> bool:
        found[:] = _children(proc.pid)
        return len(found) >= n

    wait_until(made, 60.0, what=f"{n} worker processes of pid {proc.pid}")
    return found


def _start(mode: str, **popen) -> tuple[subprocess.Popen, list[int]]:
    proc = subprocess.Popen(
        [sys.executable, "-c", RUN, mode], stderr=subprocess.PIPE, text=True, **popen
    )
    return proc, _workers_of(proc, 2)


def _end(proc: subprocess.Popen, workers: list[int]) -> None:
    """Kill what a failed test left behind."""
    for pid in [proc.pid, *workers]:
        if _alive(pid):
            os.kill(pid, signal.SIGKILL)
    proc.wait(10)


def test_results_come_in_the_order_of_the_jobs():
    jobs = [3, -1, 4, -1, -5, 9, -2, 6]
    assert run_all(abs, jobs, workers=2) == [3, 1, 4, 1, 5, 9, 2, 6]
    assert run_all(abs, jobs, workers=1) == [3, 1, 4, 1, 5, 9, 2, 6]


def test_no_jobs_give_no_results():
    assert run_all(abs, [], workers=2) == []


def test_fewer_than_one_worker_is_refused():
    with pytest.raises(DatasetError, match="workers = 0: use at least 1"):
        run_all(abs, [1, 2], workers=0)


def test_without_a_scheduler_the_jobs_run_here_whatever_the_environment_says(monkeypatch):
    # DASK_SCHEDULER_ADDRESS is the command line's default for --scheduler, not the library's:
    # a run given no scheduler never connects (here there is none to connect to)
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", "tcp://127.0.0.1:1")
    assert run_all(abs, [-1, -2, 3], workers=2) == [1, 2, 3]


def _fail_first(seconds: float) -> float:
    if seconds == 0:
        raise ValueError("job 0 failed")
    time.sleep(seconds)
    return seconds


def test_an_error_in_a_job_ends_the_other_workers_without_waiting_for_their_jobs():
    start = time.monotonic()
    with pytest.raises(ValueError, match="job 0 failed"):
        run_all(_fail_first, [0, 60.0, 60.0, 60.0], workers=2)
    assert time.monotonic() - start < 30.0  # the other jobs take a minute
    # killed, they are gone as soon as the kernel has torn them down (a fork of this large
    # test process: once over 2 s on a loaded machine)
    wait_until(lambda: multiprocessing.active_children() == [], 30, what="the workers' ends")


def _dispositions(_: object) -> tuple:
    return tuple(signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP))


def test_workers_ignore_ctrl_c_and_end_on_sigterm_and_sighup_whatever_the_parent_does():
    def handler(signum, frame):  # a parent's, like the CLI's
        raise KeyboardInterrupt

    before = {s: signal.signal(s, handler) for s in (signal.SIGTERM, signal.SIGHUP)}
    try:
        got = run_all(_dispositions, [0, 1], workers=2)
    finally:
        for s, h in before.items():
            signal.signal(s, h)
    assert got == [(signal.SIG_IGN, signal.SIG_DFL, signal.SIG_DFL)] * 2


def test_sigterm_to_the_parent_tears_its_workers_down():
    proc, workers = _start("unwind")
    try:
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(30) == 128 + signal.SIGTERM
        wait_until(lambda: not any(map(_alive, workers)), GONE_S, what="the workers gone")
    finally:
        _end(proc, workers)


@pytest.mark.skipif(sys.platform != "linux", reason="the parent-death signal is Linux's")
def test_kill_9_to_the_parent_takes_its_workers_with_it():
    proc, workers = _start("plain")
    try:
        proc.kill()
        proc.wait(30)
        wait_until(lambda: not any(map(_alive, workers)), GONE_S, what="the workers gone")
    finally:
        _end(proc, workers)


def test_ctrl_c_at_the_terminal_is_handled_by_the_parent_alone():
    # the terminal signals the whole process group; only the parent's interrupt is reported
    proc, workers = _start("plain", start_new_session=True)
    try:
        os.killpg(proc.pid, signal.SIGINT)
        assert proc.wait(30) != 0
        wait_until(lambda: not any(map(_alive, workers)), GONE_S, what="the workers gone")
        assert proc.stderr.read().count("KeyboardInterrupt") == 1
    finally:
        _end(proc, workers)


def test_sigterm_to_eval_doorplates_leaves_no_worker_behind(tmp_path):
    # two simulated views, each copied 20 times: long enough a run to be signalled in it
    views = tmp_path / "views"
    made = subprocess.run(
        [MAILBOT, "sim", "dataset", "--kind", "doorplates", "--frames", "2", "--out", views],
        capture_output=True,
        timeout=120,
    )
    assert made.returncode == 0, made.stderr
    labels = [json.loads(line) for line in (views / "labels.jsonl").read_text().splitlines()]
    copies = []
    for k in range(20):
        for label in labels:
            name = f"copy{k:02d}_{label['image']}"
            shutil.copyfile(views / label["image"], views / name)
            copies.append(json.dumps({**label, "image": name}))
    (views / "labels.jsonl").write_text("\n".join(copies) + "\n")
    proc = subprocess.Popen(
        [MAILBOT, "eval", "doorplates", views, "--out", tmp_path / "out", "--workers", "2"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    workers = _workers_of(proc, 2)
    try:
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(30) == 128 + signal.SIGTERM, proc.stderr.read()
        wait_until(lambda: not any(map(_alive, workers)), GONE_S, what="the workers gone")
    finally:
        _end(proc, workers)
