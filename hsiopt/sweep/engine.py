"""Dask distributed behind hsiopt's sweeps and studies: where the points run.

A *scheduler* choice is one of

- ``"none"`` (or ``None``): in this process, one point after another (tests, debugging);
- ``"local"``: a :class:`distributed.LocalCluster` started here, one single-threaded worker process
  per core (``workers`` to change it), closed again at the end;
- an address such as ``"tcp://10.0.0.5:8786"``: a running ``dask scheduler`` with its workers (a
  cluster of your own, or one from dask-jobqueue: docs/sweeps.md);
- a :class:`distributed.Client` you already hold (left open).

Numbers: every seed comes from the sweep's seed and the point's index, so results do not depend
on where a point runs, with one caveat. Dask starts its workers with ``OMP_NUM_THREADS=1`` (its
``distributed.nanny.pre-spawn-environ``), and OpenBLAS/LAPACK results (dense eigenvalues) can
differ in the last bits (~1e-14 relative) between a process whose BLAS started with one thread
and one that started with several. ``hsiopt sweep --scheduler none`` therefore sets the same
variables before numpy loads (:data:`WORKER_ENVIRON`); a library caller that loaded numpy already
gets agreement to those last bits.

Memory: Dask also sets ``MALLOC_TRIM_THRESHOLD_=65536`` in its workers, so that glibc hands freed
memory back to the OS. Setting any such variable switches off glibc's adaptive mmap threshold, so
every numpy array above 128 KiB is mapped and unmapped afresh: on a 30-agent stability point
(matrices of a few hundred KiB) the worker's task thread took 10^4-10^5 page faults per 40 points
against under 100 in a plain process. hsiopt's own local cluster leaves the variable unset
(:data:`LOCAL_CLUSTER_CONFIG`; unless it is set in the environment), so glibc adapts as in the
serial run; our sweep tasks are short and their memory small. A cluster of your own keeps its
configuration.

Resilience is Dask's own: a task whose worker dies is rescheduled on another worker (up to
``distributed.scheduler.allowed-failures`` times, then the point fails with ``KilledWorker``), and
a task that raises is retried ``retries`` times. Workers need hsiopt installed; nothing else is
shared (inputs travel with the tasks).
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Callable, Iterable, Iterator
from typing import Any

from hsiopt.errors import InputError

#: Seconds to wait for an address to answer and for it to have a worker (default).
CONNECT_TIMEOUT = 10.0

#: What Dask sets in its worker processes' environment (``distributed.nanny.pre-spawn-environ``).
WORKER_ENVIRON = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}

#: Dask configuration of hsiopt's local cluster (``None`` unsets a pre-spawn variable; see the
#: module docstring, "Memory").
LOCAL_CLUSTER_CONFIG = {"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}


def describe(scheduler) -> str:
    """A short name of a scheduler choice: ``none``, ``local`` or the address."""
    if scheduler is None or scheduler == "none":
        return "none"
    if isinstance(scheduler, str):
        return scheduler
    return getattr(getattr(scheduler, "scheduler", None), "address", None) or "client"


@contextlib.contextmanager
def dask_client(scheduler="local", workers: int | None = None, timeout: float = CONNECT_TIMEOUT,
                dashboard: str | None = ":8787"):
    """Yield a :class:`distributed.Client` for ``scheduler`` (``None`` for ``"none"``).

    Parameters
    ----------
    scheduler : {"none", "local"}, str, Client or None
        See the module docstring.
    workers : int, optional
        Worker processes of a ``"local"`` cluster (default: one per core, ``dask.system.CPU_COUNT``).
    timeout : float
        Seconds to wait for an address to answer and to have at least one worker (s).
    dashboard : str or None
        Address of a local cluster's dashboard (``":8787"``; a free port if that one is taken);
        ``None``: no dashboard.

    Raises
    ------
    InputError
        The address does not answer, or its scheduler has no worker, within ``timeout``.
    """
    if scheduler is None or scheduler == "none":
        yield None
        return
    if not isinstance(scheduler, str):  # a Client of the caller's: use it, leave it open
        yield scheduler
        return
    import logging
    import warnings

    from distributed import Client, LocalCluster

    if scheduler == "local":
        import dask
        from dask.system import CPU_COUNT

        n_workers = workers or CPU_COUNT
        with warnings.catch_warnings(), dask.config.set(LOCAL_CLUSTER_CONFIG):
            warnings.simplefilter("ignore")  # "port 8787 is already in use" -> a free port is used
            cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                                   dashboard_address=dashboard,
                                   silence_logs=logging.ERROR,
                                   preload=["hsiopt.sweep._worker_preload"])
        try:
            with Client(cluster) as client:
                yield client
        finally:
            cluster.close()
        return
    if workers is not None:
        raise InputError("--workers applies to --scheduler local only (an address brings its own)")
    address = scheduler if "://" in scheduler else f"tcp://{scheduler}"
    logging.getLogger("distributed").setLevel(logging.CRITICAL)  # the one-line error says it all
    problem = _probe(address, timeout)
    if problem is not None:
        raise InputError(f"no Dask scheduler answers at {scheduler} (waited {timeout:g} s: {problem})")
    try:
        client = Client(address, timeout=f"{timeout}s", set_as_default=False)
    except Exception as exc:  # noqa: BLE001 - it answered the probe, then went away
        raise InputError(f"cannot connect to the Dask scheduler at {scheduler}: "
                         f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}") from None
    try:
        try:
            client.wait_for_workers(1, timeout=timeout)
        except (TimeoutError, OSError):
            raise InputError(f"the Dask scheduler at {scheduler} has no worker "
                             f"(waited {timeout:g} s)") from None
        yield client
    finally:
        client.close()


def _probe(address: str, timeout: float) -> str | None:
    """Ask ``address`` for its identity; ``None`` if a Dask scheduler answered, else the problem.

    Done before a :class:`Client` is made: a Client that fails half-way (a port where some other
    server answers) leaves an object whose clean-up prints tracebacks.
    """
    import asyncio

    async def identity():
        from distributed.comm import connect

        comm = await connect(address, timeout=timeout)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    try:
        reply = asyncio.run(asyncio.wait_for(identity(), timeout))
    except TimeoutError:
        return "no answer"
    except (OSError, ValueError) as exc:  # refused, unreachable, a bad address
        return str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    except Exception:  # noqa: BLE001 - garbage in reply: some other server listens there
        return "a server answers there, but it does not speak Dask's protocol"
    if not isinstance(reply, dict) or reply.get("type") != "Scheduler":
        return "the server there is not a Dask scheduler"
    return None


def dashboard_link(client) -> str | None:
    """The dashboard's address of ``client``'s scheduler, if it serves one."""
    if client is None:
        return None
    try:
        info = client.scheduler_info()
        if "dashboard" not in info.get("services", {}):
            return None
        return client.dashboard_link
    except Exception:  # noqa: BLE001 - the address is a courtesy, never a failure
        return None


def worker_count(client) -> int:
    """Number of workers (1 for the in-process ``"none"``)."""
    if client is None:
        return 1
    return len(client.scheduler_info().get("workers", {})) or 1


def _ship_by_value(function: Callable) -> None:
    """Pickle functions of the ``studies`` scripts by value: workers have hsiopt, not studies/."""
    module = getattr(function, "__module__", "") or ""
    if module == "studies" or module.startswith("studies."):
        import cloudpickle

        cloudpickle.register_pickle_by_value(sys.modules[module])


def run_tasks(function: Callable, items: Iterable, client=None, *, shared: tuple = (),
              keys: list[str] | None = None, retries: int = 1) -> Iterator[tuple[int, bool, Any]]:
    """Run ``function(*shared, item)`` for every item; yield ``(position, ok, result)`` as each ends.

    Parameters
    ----------
    function : callable
        A module-level function (it is pickled to the workers).
    items : iterable
        One item per task.
    client : distributed.Client or None
        ``None`` runs the tasks here, in order.
    shared : tuple
        Arguments common to every task, sent to each worker once (``Client.scatter``).
    keys : list of str, optional
        Dask keys of the tasks (unique); default: random.
    retries : int
        Retries of a task that raises (Dask's ``retries``).

    Yields
    ------
    position : int
        Index of the item in ``items``.
    ok : bool
        False if the task raised (after its retries) or failed on the cluster.
    result : object
        The return value, or the exception.

    Stopping the iteration early (an exception in the caller, Ctrl-C) cancels the tasks that have
    not finished.
    """
    items = list(items)
    if client is None:
        for position, item in enumerate(items):
            try:
                result = function(*shared, item)
            except Exception as exc:  # noqa: BLE001 - handed to the caller like a Dask failure
                yield position, False, exc
            else:
                yield position, True, result
        return
    from distributed import as_completed

    _ship_by_value(function)
    scattered = [client.scatter([value], broadcast=True, hash=False)[0] for value in shared]
    futures = client.map(function, *([s] * len(items) for s in scattered), items,
                         key=keys, pure=False, retries=retries)
    position = {future.key: i for i, future in enumerate(futures)}
    try:
        for future, result in as_completed(futures, loop=client.loop, with_results=True,
                                           raise_errors=False):
            ok = future.status == "finished"
            if not ok:
                result = result[1] if isinstance(result, tuple) and len(result) == 3 else result
            yield position[future.key], ok, result
            future.release()
    finally:
        client.cancel([f for f in futures if not f.done()])
        client.cancel(scattered)


def map_tasks(function: Callable, items: Iterable, scheduler=None, *, shared: tuple = (),
              workers: int | None = None) -> list:
    """``[function(*shared, item) for item in items]`` on ``scheduler``, in the items' order.

    ``scheduler`` as in :func:`dask_client` (``None``: in this process). The first task that
    fails raises its exception here. This is what the studies run their grids through.
    """
    items = list(items)
    results: list = [None] * len(items)
    with dask_client(scheduler, workers=workers) as client:
        tasks = run_tasks(function, items, client, shared=shared)
        with contextlib.closing(tasks):
            for position, ok, result in tasks:
                if not ok:
                    raise result
                results[position] = result
    return results
