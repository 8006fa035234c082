"""The local cluster's worker preload: SIGINT ignored, the shutdown heartbeat record dropped."""

import logging

from hsiopt.sweep import _worker_preload


def test_heartbeat_failure_is_dropped_other_errors_pass(caplog):
    logger = logging.getLogger("distributed.worker")
    saved = list(logger.filters)
    try:
        _worker_preload.dask_setup(None)
        _worker_preload.dask_setup(None)  # a second preload adds no second filter
        assert sum(isinstance(f, _worker_preload._DropHeartbeatFailure) for f in logger.filters) == 1
        with caplog.at_level(logging.ERROR, logger="distributed.worker"):
            logger.error("Failed to communicate with scheduler during heartbeat.")
            logger.error("Compute Failed")
        assert [r.getMessage() for r in caplog.records] == ["Compute Failed"]
    finally:
        logger.filters[:] = saved
        import signal
        signal.signal(signal.SIGINT, signal.default_int_handler)
