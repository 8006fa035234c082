"""Dask preload of the workers of hsiopt's local cluster (``LocalCluster(preload=[...])``).

Ctrl-C in a terminal reaches every process of the group; the driver stops the sweep and closes
the cluster, so the workers ignore SIGINT instead of each printing a KeyboardInterrupt traceback.

In this cluster the scheduler runs inside the driver's process (``LocalCluster``), so a worker
whose heartbeat cannot reach it is watching the driver close: Dask logs that at ERROR level with
a traceback ("Failed to communicate with scheduler during heartbeat"), which would reach the
user's terminal after every interrupted sweep. The workers drop that one record; everything else
they log at ERROR still shows.
"""

import logging
import signal
import threading

HEARTBEAT_FAILURE = "Failed to communicate with scheduler during heartbeat"


class _DropHeartbeatFailure(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        return not str(record.msg).startswith(HEARTBEAT_FAILURE)


def dask_setup(worker) -> None:  # noqa: ARG001 - Dask's preload hook
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    logger = logging.getLogger("distributed.worker")
    if not any(isinstance(f, _DropHeartbeatFailure) for f in logger.filters):
        logger.addFilter(_DropHeartbeatFailure())
