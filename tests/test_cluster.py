"""Tests of navigation.parallel on a Dask cluster: a real scheduler and two real worker
processes (``distributed.LocalCluster``), made once for the module.

What they hold the cluster to: the results of local processes, item by item and in order (a
pure function, randomised trials through ``mailbot simulate --trials --scheduler``, and
``eval positioning``); a job's exception raised as it was raised; the run's jobs gone from the
cluster when the caller is interrupted or terminated; a clear error for every way a cluster
cannot be used (no Dask installed, an unreachable scheduler, one without workers or with
workers that run another mailbot, a job that kills its worker); DASK_SCHEDULER_ADDRESS.
"""

import contextlib
import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from waiting import wait_until

from navigation.errors import UsageError, WorldError
from navigation.eval.positioning import evaluate_positioning
from navigation.parallel import run_all
from navigation.sim.datasets.corridor import write_render_dataset
from navigation.world import load_world

distributed = pytest.importorskip("distributed", reason="the cluster extra: mailbot[cluster]")
import dask  # noqa: E402  (installed with distributed)

MAILBOT = str(Path(sys.executable).parent / "mailbot")
TRIALS = 4
SEED = 38  # seeds 38 to 41: four deliveries to the near doors, the shortest missions
# what differs between two runs of the same trials: how fast the machine ran them
WALL_TIME_KEYS = {"wall_time_s", "speedup", "speedup_median"}
GONE_S = 30.0  # the bound for what is waited for here; it comes in well under a second
# `mailbot` without Dask: `import distributed` fails, as it does where it is not installed
NO_DASK = (
    "import sys; sys.modules['distributed'] = None; "
    "from navigation.cli.entry import main; sys.exit(main(sys.argv[1:]))"
)


# this process's environment before any cluster: a nanny started here sets its workers'
# variables in it (MALLOC_TRIM_THRESHOLD_, OMP_NUM_THREADS, ...), for every later child
ENVIRONMENT = {
    k: v for k, v in os.environ.items() if k not in ("MAILBOT_CONFIG", "DASK_SCHEDULER_ADDRESS")
}


@pytest.fixture(scope="module")
def cluster():
    before = dict(os.environ)
    try:
        with distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
        ) as made:
            yield made
    finally:  # the tests after these run their commands as before
        os.environ.clear()
        os.environ.update(before)


@pytest.fixture(scope="module")
def client(cluster):
    """A client of the cluster's own, to watch what it runs."""
    with distributed.Client(cluster, set_as_default=False) as watcher:
        yield watcher


def _simulate(out: Path, *options: str) -> subprocess.CompletedProcess:
    """``mailbot simulate --trials 4 --seed 38 --out OUT OPTIONS``, in a process of its own."""
    command = ["simulate", "--trials", str(TRIALS), "--seed", str(SEED), "--out", str(out)]
    return subprocess.run(
        [MAILBOT, *command, *options], capture_output=True, text=True, env=_env(), timeout=300
    )


@pytest.fixture(scope="module")
def local_trials(tmp_path_factory) -> dict:
    """trials.json of ``mailbot simulate --trials 4`` on two local processes."""
    out = tmp_path_factory.mktemp("trials")
    done = _simulate(out, "--workers", "2")
    assert done.returncode == 0, done.stderr
    return json.loads((out / "trials.json").read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    """Three simulated positioning views with labels (seed 21)."""
    out = tmp_path_factory.mktemp("positioning")
    write_render_dataset("positioning", out, 3, 21)
    return out


@pytest.fixture(scope="module")
def local_positioning(dataset, tmp_path_factory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("local")
    return out, evaluate_positioning(dataset, out, workers=2)


def _env(**extra: str) -> dict:
    """The environment for a `mailbot` process: this one's before the cluster, without a
    configuration file or a scheduler, and ``extra``."""
    return {**ENVIRONMENT, **extra}


def _without(data, keys: set):
    """``data`` (JSON) without the keys ``keys`` at any depth."""
    if isinstance(data, dict):
        return {k: _without(v, keys) for k, v in data.items() if k not in keys}
    if isinstance(data, list):
        return [_without(v, keys) for v in data]
    return data


def _as_json(data):
    return json.loads(json.dumps(data))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _one_error_line(stderr: str) -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), stderr
    return lines[0]


# --- the same results --------------------------------------------------------------------------


def test_a_pure_function_gives_the_local_results_in_the_order_of_the_jobs(cluster, client):
    jobs = [17, 3, 0, 25, 9, 1, 12] * 30  # 210 jobs: several to a task
    expected = [math.factorial(n) for n in jobs]
    seen: list[int] = []

    def progress(items, total):
        assert total == len(jobs)
        for item in items:
            seen.append(item)
            yield item

    with distributed.get_task_stream(client) as stream:
        got = run_all(math.factorial, jobs, scheduler=cluster.scheduler_address, progress=progress)
    assert got == expected == run_all(math.factorial, jobs, workers=2)
    assert sorted(seen) == sorted(expected)  # the bar saw every result, as they came
    ran = [t for t in stream.data if t["key"].startswith("math.factorial-")]
    assert 1 < len(ran) < len(jobs)  # batches, on the workers
    assert {t["worker"] for t in ran} <= set(cluster.scheduler_info["workers"])


def test_trials_on_the_cluster_write_the_summary_of_local_processes(
    cluster, client, local_trials, tmp_path
):
    with distributed.get_task_stream(client) as stream:
        done = _simulate(tmp_path, "--scheduler", cluster.scheduler_address)
    assert done.returncode == 0, done.stderr
    written = json.loads((tmp_path / "trials.json").read_text(encoding="utf-8"))
    assert _without(written, WALL_TIME_KEYS) == _without(local_trials, WALL_TIME_KEYS)
    assert [r["seed"] for r in written["trials"]] == list(range(SEED, SEED + TRIALS))
    assert written["summary"]["successes"] == TRIALS  # trials that did something
    assert any(t["key"].startswith("navigation.cli.simulate._trial-") for t in stream.data)


@pytest.mark.skipif(sys.platform != "linux", reason="glibc's malloc, Linux's rusage")
def test_workers_a_nanny_started_reuse_large_blocks(cluster):
    # a simulated frame makes arrays of a few MB: with the nanny's malloc settings each was
    # mapped afresh and faulted in page by page, and a trial took 2.3 times as long
    blocks, pages = 50, (1 << 20) // 4096

    def faults(_: int) -> int:
        """Page faults of this thread while it makes 50 arrays of 1 MiB, one at a time."""
        import resource

        import numpy as np

        before = resource.getrusage(resource.RUSAGE_THREAD).ru_minflt
        for _ in range(blocks):
            np.ones(1 << 17)  # 1 MiB, every page written
        return resource.getrusage(resource.RUSAGE_THREAD).ru_minflt - before

    for got in run_all(faults, [0, 1], scheduler=cluster.scheduler_address):
        assert got < blocks * pages / 10  # the heap's blocks again, not 50 new mappings


def test_eval_positioning_on_the_cluster_equals_local_processes(
    cluster, local_positioning, dataset, tmp_path
):
    local_out, local = local_positioning
    out = tmp_path / "cluster"
    results = evaluate_positioning(dataset, out, scheduler=cluster.scheduler_address)
    timing = {"time_ms"}
    assert _without(results, timing) == _without(local, timing)
    assert [r["image"] for r in results["images"]] == [r["image"] for r in local["images"]]
    for r in results["images"]:  # the workers drew the same pictures
        assert (out / r["annotated"]).read_bytes() == (local_out / r["annotated"]).read_bytes()


def test_replay_on_the_cluster_equals_local_processes(cluster, tmp_path):
    from navigation.eval.replay import replay_recording
    from navigation.sim.delivery import run_delivery
    from navigation.sim.scenario import make_scenario
    from navigation.world import default_world

    path = tmp_path / "run.mcap"
    scenario = make_scenario(default_world(), 2, "Álvaro Muñoz")
    run_delivery(scenario, engine="template", recording=path)
    local = replay_recording(path, workers=2)
    remote = replay_recording(path, scheduler=cluster.scheduler_address)
    assert remote.to_json() == local.to_json()
    assert remote.agrees and remote.counts() == local.counts()


def test_the_environment_variable_names_the_scheduler(
    cluster, client, local_positioning, dataset, tmp_path
):
    out = tmp_path / "cluster"
    with distributed.get_task_stream(client) as stream:
        done = subprocess.run(
            [MAILBOT, "eval", "positioning", dataset, "--out", out, "--json"],
            capture_output=True,
            text=True,
            env=_env(DASK_SCHEDULER_ADDRESS=cluster.scheduler_address),
            timeout=120,
        )
    assert done.returncode == 0, done.stderr
    assert any(t["key"].startswith("navigation.eval.positioning._evaluate-") for t in stream.data)
    written = json.loads((out / "results.json").read_text(encoding="utf-8"))
    assert _without(written, {"time_ms"}) == _without(_as_json(local_positioning[1]), {"time_ms"})


# --- errors of jobs ----------------------------------------------------------------------------


def _raised(func, jobs, **where) -> BaseException:
    with pytest.raises(Exception) as caught:
        run_all(func, jobs, **where)
    return caught.value


@pytest.mark.parametrize(
    ("func", "bad"),
    [(int, "x"), (load_world, Path("/nonexistent/map.toml"))],
    ids=["ValueError", "WorldError"],
)
def test_a_job_that_raises_on_a_worker_raises_its_exception_here(cluster, func, bad):
    there = _raised(func, [bad, bad], scheduler=cluster.scheduler_address)
    here = _raised(func, [bad])  # one job: in this process, as it was raised
    assert type(there) is type(here) and str(there) == str(here)
    if func is load_world:
        assert isinstance(there, WorldError) and "/nonexistent/map.toml" in str(there)


# --- interrupted -------------------------------------------------------------------------------


def _run_keys(client, prefix: str) -> list[str]:
    """The scheduler's tasks whose keys start with ``prefix``."""
    keys = client.run_on_scheduler(lambda dask_scheduler: list(dask_scheduler.tasks))
    return [k for k in keys if isinstance(k, str) and k.startswith(prefix)]


def _mailbot_clients(client) -> list[str]:
    ids = client.run_on_scheduler(lambda dask_scheduler: list(dask_scheduler.clients))
    return [i for i in ids if i.startswith("Client-mailbot-")]


def test_ctrl_c_while_waiting_cancels_the_runs_jobs_and_closes_its_client(cluster, client):
    def interrupted(items, total):
        for _ in items:
            raise KeyboardInterrupt  # as Ctrl-C lands while the bar waits for the next

    jobs = [0.0] + [1.0] * 9  # a second each, on two workers: most have not started
    start = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        run_all(time.sleep, jobs, scheduler=cluster.scheduler_address, progress=interrupted)
    assert time.monotonic() - start < 15.0  # the jobs would take 5 s; closing is bounded
    wait_until(lambda: not _run_keys(client, "time.sleep-"), GONE_S, what="the run's tasks gone")
    wait_until(lambda: not _mailbot_clients(client), GONE_S, what="the run's client gone")


# a run of two-second jobs on the cluster, in a process of its own that handles signals as the
# CLI does (SIGTERM raised in the main thread)
RUN = """
import sys, time
from navigation.cli.signals import handled, report
from navigation.parallel import run_all

with handled():
    try:
        run_all(time.sleep, [2.0] * 20, scheduler=sys.argv[1])
    except KeyboardInterrupt as err:
        sys.exit(report(err))
"""


def test_sigterm_cancels_the_runs_jobs_and_ends_the_command(cluster, client):
    proc = subprocess.Popen(
        [sys.executable, "-c", RUN, cluster.scheduler_address],
        stderr=subprocess.PIPE,
        text=True,
        env=_env(),
    )
    try:
        wait_until(lambda: any(client.processing().values()), 60, what="the jobs started")
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(30) == 128 + signal.SIGTERM
        assert _one_error_line(proc.stderr.read()) == "error: terminated by SIGTERM"
        wait_until(lambda: not _run_keys(client, "time.sleep-"), GONE_S, what="tasks gone")
        wait_until(lambda: not any(client.processing().values()), GONE_S, what="nothing to do")
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)


def test_kill_9_to_the_caller_leaves_none_of_its_jobs_on_the_cluster(cluster, client):
    proc = subprocess.Popen([sys.executable, "-c", RUN, cluster.scheduler_address], env=_env())
    try:
        wait_until(lambda: any(client.processing().values()), 60, what="the jobs started")
        proc.kill()
        proc.wait(30)
        wait_until(lambda: not _run_keys(client, "time.sleep-"), GONE_S, what="tasks gone")
        wait_until(lambda: not any(client.processing().values()), GONE_S, what="nothing to do")
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)


# --- a cluster that cannot be used ---------------------------------------------------------------


@contextlib.contextmanager
def _bare_scheduler():
    """The address of a scheduler (on TCP, in this process) without workers."""
    with distributed.LocalCluster(n_workers=0, processes=True, dashboard_address=":0") as bare:
        yield bare.scheduler_address


@contextlib.contextmanager
def _worker(address: str, env: dict, cwd: Path | None = None):
    """A `dask worker` process of the scheduler at ``address`` (in ``cwd``), ended on
    leaving."""
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "distributed.cli.dask_worker",
            address,
            "--nthreads",
            "1",
            "--no-nanny",
        ],
        env=env,
        cwd=cwd,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        yield proc
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(10)


@contextlib.contextmanager
def _silent_port():
    """A TCP port that takes connections and never says a word, as a stuck scheduler."""
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen()
        server.settimeout(60)
        yield server


@pytest.mark.parametrize("listening", [False, True], ids=["nobody listens", "never answers"])
def test_a_scheduler_that_does_not_answer_is_named_within_the_connect_timeout(listening):
    with contextlib.ExitStack() as stack:
        if listening:
            port = stack.enter_context(_silent_port()).getsockname()[1]
            address = f"tcp://127.0.0.1:{port}"
        else:
            address = f"tcp://127.0.0.1:{_free_port()}"
        start = time.monotonic()
        with pytest.raises(UsageError, match="connect timeout") as caught:
            run_all(abs, [1, 2], scheduler=address, connect_timeout_s=1.0)
        assert time.monotonic() - start < 6.0
    assert f"scheduler {address}: no answer within 1 s" in str(caught.value)
    assert "dask scheduler" in str(caught.value)


def test_sigterm_while_connecting_ends_the_command_at_once():
    with _silent_port() as server:
        address = f"tcp://127.0.0.1:{server.getsockname()[1]}"
        proc = subprocess.Popen(
            [sys.executable, "-c", RUN, address], stderr=subprocess.PIPE, text=True, env=_env()
        )
        try:
            server.accept()[0].close()  # it is connecting (the scheduler's answer never comes)
            start = time.monotonic()
            proc.send_signal(signal.SIGTERM)
            assert proc.wait(30) == 128 + signal.SIGTERM
            # not after the client's own tear-down at the interpreter's exit (twice the connect
            # timeout), nor with its traceback
            assert time.monotonic() - start < 8.0
            assert _one_error_line(proc.stderr.read()) == "error: terminated by SIGTERM"
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait(10)


def test_a_scheduler_without_workers_is_named_within_the_timeout():
    with _bare_scheduler() as address:
        start = time.monotonic()
        with pytest.raises(UsageError, match="has no workers") as caught:
            run_all(abs, [1, 2], scheduler=address, connect_timeout_s=0.5)
        assert time.monotonic() - start < 6.0
    assert f"dask worker {address}" in str(caught.value)


@pytest.mark.parametrize("address", ["localhost", "tcp://", "http://host:8786"])
def test_what_is_not_an_address_is_refused_at_once(address):
    with pytest.raises(
        UsageError, match=r"is not a scheduler's address \(.*\); give one like tcp://HOST:8786"
    ):
        run_all(abs, [1], scheduler=address)


def test_workers_and_a_scheduler_together_are_refused():
    with pytest.raises(UsageError, match="give one of them"):
        run_all(abs, [1], workers=2, scheduler="tcp://127.0.0.1:8786")


def test_without_dask_the_scheduler_asks_for_the_extra_and_local_runs_go_on(dataset, tmp_path):
    command = [sys.executable, "-c", NO_DASK, "eval", "positioning", dataset, "--out"]
    asked = subprocess.run(
        [*command, tmp_path / "a", "--scheduler", "tcp://127.0.0.1:8786"],
        capture_output=True,
        text=True,
        env=_env(),
        timeout=120,
    )
    assert asked.returncode == 1
    line = _one_error_line(asked.stderr)
    assert "needs Dask distributed" in line and line.endswith("pip install 'mailbot[cluster]'")
    local = subprocess.run(
        [*command, tmp_path / "b", "--workers", "2"],
        capture_output=True,
        text=True,
        env=_env(),
        timeout=120,
    )
    assert local.returncode == 0, local.stderr
    assert (tmp_path / "b" / "results.json").is_file()


def test_workers_that_run_another_mailbot_are_named(tmp_path):
    # a worker whose Python finds another mailbot's metadata first (an older install, say)
    other = tmp_path / "site" / "mailbot-0.0.9.dist-info"
    other.mkdir(parents=True)
    (other / "METADATA").write_text("Metadata-Version: 2.1\nName: mailbot\nVersion: 0.0.9\n")
    path = os.pathsep.join([str(tmp_path / "site"), *filter(None, [os.environ.get("PYTHONPATH")])])
    with (
        _bare_scheduler() as address,
        # away from the source tree, whose mailbot.egg-info (an editable install's) would be
        # found first on the worker's path
        _worker(address, {**_env(), "PYTHONPATH": path}, cwd=tmp_path),
        pytest.raises(UsageError, match=r"\(0\.0\.9\) do not run mailbot") as caught,
    ):
        run_all(abs, [1], scheduler=address, connect_timeout_s=30)
    assert "install the same version on every worker" in str(caught.value)


def test_a_job_that_kills_its_worker_is_named():
    # the scheduler gives up on a job the first time its worker dies (by default, the fourth)
    with (
        dask.config.set({"distributed.scheduler.allowed-failures": 0}),
        _bare_scheduler() as address,
        _worker(address, _env()),
        pytest.raises(UsageError, match="a job ended the worker that ran it") as caught,
    ):
        run_all(os._exit, [3], scheduler=address, connect_timeout_s=30)
    assert f"scheduler {address}" in str(caught.value)
