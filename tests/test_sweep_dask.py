"""hsiopt.sweep on a real Dask cluster: a ``dask scheduler`` and two ``dask worker`` processes on
loopback (started here, or the ones ``.ci/run`` starts: ``HSIOPT_DASK_SCHEDULER``).

Each pytest-xdist process starts its own cluster on its own ports of this machine's range
18786-18799 (gw0: 18786-18790, gw1: 18792-18796; 18798 is the local cluster's dashboard). Where
no cluster can be had the tests are skipped, except under ``CI=true``, where they fail.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hsiopt.sweep.driver import SweepInterrupted, run_sweep
from hsiopt.sweep.spec import parse_sweep
from hsiopt.sweep.store import read_results

TRIANGLE = {"polygon": "0,0;10,0;5,8", "agents": 20, "scale": 10, "scan_points": 6, "tol": 1e-2}
TIMING = {"sweep.seconds", "sweep.worker"}
FORTY = {"task": "stability", "base": TRIANGLE, "seed": 11,
         "grid": {"radius": [15, 25, 40, 90, 150], "kp": [0.01, 0.03, 0.1, 0.9],
                  "alpha": [0.15, 0.5]}}


def _unavailable(message: str):
    if os.environ.get("CI", "").lower() == "true":
        pytest.fail(f"Dask cluster needed under CI: {message}")
    pytest.skip(message)


def _base_port() -> int:
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    index = int(worker[2:]) if worker.startswith("gw") and worker[2:].isdigit() else 0
    if index > 1:
        _unavailable(f"only two pytest-xdist processes have ports here ({worker})")
    return 18786 + 6 * index


@pytest.fixture(scope="module")
def scheduler():
    """Address of a running Dask scheduler with two workers."""
    from distributed import Client

    from hsiopt.sweep.engine import _probe

    address = os.environ.get("HSIOPT_DASK_SCHEDULER")
    if address:
        problem = _probe(address, 10.0)
        if problem is not None:
            _unavailable(f"HSIOPT_DASK_SCHEDULER={address}: {problem}")
        yield address
        return
    base = _base_port()
    address = f"tcp://127.0.0.1:{base}"
    dask = [sys.executable, "-m", "dask"]
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    processes = [subprocess.Popen([*dask, "scheduler", "--host", "127.0.0.1", "--port", str(base),
                                   "--no-dashboard"], **quiet)]
    for k in range(2):
        processes.append(subprocess.Popen(
            [*dask, "worker", address, "--host", "127.0.0.1", "--nthreads", "1", "--nworkers", "1",
             "--worker-port", str(base + 1 + k), "--nanny-port", str(base + 3 + k),
             "--no-dashboard"], **quiet))
    try:
        try:
            with Client(address, timeout="60s") as client:
                client.wait_for_workers(2, timeout=120)
        except (OSError, TimeoutError) as exc:
            _unavailable(f"could not start a scheduler and two workers at {address}: {exc}")
        yield address
    finally:
        for process in reversed(processes):  # workers first, then the scheduler
            process.terminate()
        for process in processes:
            try:
                process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()


def rows_without_timing(path):
    return [{k: v for k, v in r.items() if k not in TIMING} for r in read_results(path)]


@pytest.fixture(scope="module")
def serial_table(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    run_sweep(parse_sweep(FORTY), out, scheduler="none", progress=False)
    return rows_without_timing(out / "results.parquet")


def test_forty_points_on_the_cluster_equal_the_serial_table(scheduler, serial_table, tmp_path):
    report = run_sweep(parse_sweep(FORTY), tmp_path, scheduler=scheduler, progress=False)
    assert report["workers"] >= 2 and report["computed"] == 40 and report["failed"] == 0
    assert rows_without_timing(tmp_path / "results.parquet") == serial_table
    workers = {r["sweep.worker"] for r in read_results(tmp_path / "results.parquet")}
    assert len(workers) >= 2 and all(w.startswith("tcp://") for w in workers)
    # the numbers themselves: the exact stability limit lies above Theorem 1's bound everywhere
    for row in serial_table:
        assert row["kp_max_exact"] > row["theorem_bound"]
        assert row["stable"] == (row["spectral_radius"] < 1)


def test_killing_a_worker_mid_sweep_still_gives_each_point_once(scheduler, serial_table, tmp_path):
    from distributed import Client

    killed = []
    with Client(scheduler, timeout="30s") as client:
        def kill_a_busy_worker(row):
            if killed:
                return
            busy = [w for w, keys in client.processing().items() if keys]
            if not busy:
                return
            pid = client.run(os.getpid, workers=[busy[0]])[busy[0]]
            os.kill(pid, signal.SIGKILL)  # the worker process dies; its nanny starts a new one
            killed.append(busy[0])

        report = run_sweep(parse_sweep(FORTY), tmp_path, scheduler=client, progress=False,
                           on_row=kill_a_busy_worker)
        assert killed, "no worker was busy to be killed"
        client.wait_for_workers(2, timeout=120)  # leave the cluster as it was found
    rows = read_results(tmp_path / "results.parquet")
    assert [r["sweep.point"] for r in rows] == list(range(40))
    assert report["failed"] == 0 and all(r["sweep.error"] is None for r in rows)
    assert rows_without_timing(tmp_path / "results.parquet") == serial_table


def test_rerun_after_an_interruption_computes_only_the_missing_points(scheduler, serial_table,
                                                                      tmp_path):
    finished = []

    def interrupt(row):
        finished.append(row["sweep.point"])
        if len(finished) == 12:
            raise KeyboardInterrupt

    with pytest.raises(SweepInterrupted):
        run_sweep(parse_sweep(FORTY), tmp_path, scheduler=scheduler, progress=False, on_row=interrupt)
    partial = read_results(tmp_path / "results.parquet")
    assert sorted(r["sweep.point"] for r in partial) == sorted(finished)
    computed = []
    report = run_sweep(parse_sweep(FORTY), tmp_path, scheduler=scheduler, progress=False,
                       on_row=lambda row: computed.append(row["sweep.point"]))
    assert (report["skipped"], report["computed"]) == (12, 28)
    assert sorted(computed) == sorted(set(range(40)) - set(finished))
    full = read_results(tmp_path / "results.parquet")
    kept = {r["sweep.point"]: r for r in partial}
    assert all(full[i] == kept[i] for i in kept)
    assert rows_without_timing(tmp_path / "results.parquet") == serial_table


def test_studies_map_through_the_cluster_in_order(scheduler):
    import math
    import operator

    from hsiopt.sweep.engine import map_tasks

    assert map_tasks(math.factorial, range(25), scheduler) == [math.factorial(i) for i in range(25)]
    assert map_tasks(operator.truediv, [1, 2, 4], scheduler, shared=(1.0,)) == [1.0, 0.5, 0.25]
    with pytest.raises(ZeroDivisionError):
        map_tasks(operator.truediv, [1, 0, 2], scheduler, shared=(1.0,))


def test_cli_on_a_local_cluster_shows_the_dashboard_and_stops_cleanly_on_ctrl_c(serial_table,
                                                                                tmp_path):
    """The default scheduler: a LocalCluster with 2 workers; Ctrl-C to the whole process group."""
    path = tmp_path / "sweep.json"
    path.write_text(json.dumps(FORTY))
    out = tmp_path / "out"
    command = [sys.executable, "-m", "hsiopt", "sweep", str(path), "--out", str(out), "--json"]
    process = subprocess.Popen([*command, "--workers", "2", "--dashboard", ":18798"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               start_new_session=True)
    deadline = time.monotonic() + 180
    while not (out / "results.parquet").exists() and process.poll() is None:
        assert time.monotonic() < deadline
        time.sleep(0.05)
    os.killpg(process.pid, signal.SIGINT)  # what Ctrl-C in a terminal does
    stdout, stderr = process.communicate(timeout=120)
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, stderr
    report = json.loads(stdout)
    assert report["scheduler"] == "local" and report["workers"] == 2
    assert report["dashboard"] is None or ":18798" in report["dashboard"]
    partial = read_results(out / "results.parquet")
    assert process.returncode in (0, 130)
    assert report["computed"] == len(partial) and len({r["sweep.key"] for r in partial}) == len(partial)
    result = subprocess.run([*command, "--scheduler", "none"], capture_output=True,
                            text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["computed"] == 40 - len(partial)
    assert rows_without_timing(out / "results.parquet") == serial_table
    assert Path(out / "results.parquet").stat().st_size > 0


def test_a_study_on_the_cluster_gives_the_serial_numbers(scheduler, tmp_path):
    """The study scripts' functions reach workers that have hsiopt but not studies/ (by value)."""
    from studies import stability_map

    serial = stability_map.main(str(tmp_path / "serial"), seed=0, quick=True)
    remote = stability_map.main(str(tmp_path / "remote"), seed=0, quick=True, scheduler=scheduler)
    # dense LAPACK eigenvalues may differ in the last bits between this process (BLAS started
    # with 2 threads) and a worker (Dask starts them with OMP_NUM_THREADS=1): docs/sweeps.md
    assert _close(remote, serial)


def _close(a, b) -> bool:
    """Equal structures; floats to 1e-12 relative, everything else exactly."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_close(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return isinstance(b, list) and len(a) == len(b) and all(map(_close, a, b))
    if isinstance(a, float) and isinstance(b, float):
        return a == pytest.approx(b, rel=1e-12, abs=1e-15)
    return a == b and type(a) is type(b)


def test_local_cluster_workers_keep_glibc_adaptive_malloc(monkeypatch):
    """Dask's MALLOC_TRIM_THRESHOLD_ is left unset in hsiopt's local workers (engine, "Memory");
    the BLAS thread variables Dask sets stay."""
    from hsiopt.sweep.engine import dask_client

    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    names = ("MALLOC_TRIM_THRESHOLD_", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")
    with dask_client("local", workers=1, dashboard=None) as client:
        seen = list(client.run(lambda: [os.environ.get(n) for n in names]).values())
    assert seen == [[None, "1", "1"]]
    assert "MALLOC_TRIM_THRESHOLD_" not in os.environ  # the nanny did not set it here either
