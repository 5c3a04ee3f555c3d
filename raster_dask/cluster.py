"""Connecting to Dask: an embedded LocalCluster of single-threaded worker processes on 127.0.0.1,
or an existing scheduler (address or scheduler file) with Dask's own security configuration
(distributed.comm.tls.* in the Dask config or DASK_DISTRIBUTED__COMM__TLS__* variables)."""
from __future__ import annotations

import contextlib
import logging
import os
import time

# seconds to reach a scheduler, start the local cluster or see a first worker
# (RASTER_CONNECT_TIMEOUT, checked with the other variables in rasterizer._env)
from rasterizer._env import connect_timeout  # noqa: E402

CONNECT_TIMEOUT = connect_timeout()
CLOSE_TIMEOUT = 20


class ClusterError(Exception):
    """The cluster cannot be reached or started (a one-line message)."""


def _quiet_logs():
    """Dask's log lines (a cancelled batch's comm errors, with tracebacks) off the terminal: the
    command reports in its own words. Called after distributed is imported, whose logging set-up
    gives its loggers their own levels."""
    import distributed  # noqa: F401  (configures its loggers on import)
    names = ["distributed", "tornado", "asyncio"] + [
        n for n in logging.root.manager.loggerDict if n.startswith(("distributed.", "tornado."))]
    for name in names:
        logging.getLogger(name).setLevel(logging.CRITICAL)


def local_cluster(n_workers: int, **kw):
    """n single-threaded worker processes (numba limited to 1 thread) bound to 127.0.0.1, no
    dashboard."""
    import dask
    from distributed import LocalCluster
    env = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
           "OPENBLAS_NUM_THREADS": "1"}
    # keep file blobs on every worker that fetched them (no replica reduction)
    with dask.config.set({"distributed.scheduler.active-memory-manager.start": False}):
        return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                            host="127.0.0.1", scheduler_port=0, dashboard_address=None,
                            worker_dashboard_address=None, silence_logs=logging.CRITICAL,
                            # the scheduler's HTTP routes (health, metrics) on a free port of
                            # 127.0.0.1 rather than a fixed :8787 another cluster may hold
                            scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                            env=env, **kw)


def _check_tls(address):
    from distributed.security import Security
    sec = Security()                       # from the Dask configuration
    if not (sec.tls_ca_file and sec.tls_client_cert):
        raise ClusterError(f"cannot connect to the Dask scheduler at {address}: tls:// needs "
                           "Dask's TLS configuration (distributed.comm.tls.ca-file, "
                           ".client.cert and .client.key, e.g. DASK_DISTRIBUTED__COMM__TLS__"
                           "CA_FILE=ca.pem)")


@contextlib.contextmanager
def connect(workers: int | None = None, scheduler: str | None = None,
            scheduler_file: str | None = None):
    """-> a distributed.Client: to `scheduler` (an address such as tcp://host:8786 or
    tls://host:8786) or the one in `scheduler_file`, else to a new LocalCluster of `workers`
    processes. The local cluster is shut down on exit, an existing one left running."""
    _quiet_logs()
    from distributed import Client
    cluster = None
    try:
        if scheduler_file:
            deadline = time.monotonic() + CONNECT_TIMEOUT      # a scheduler starting meanwhile
            while not os.path.isfile(scheduler_file) and time.monotonic() < deadline:
                time.sleep(0.1)
            if not os.path.isfile(scheduler_file):
                raise ClusterError(f"{scheduler_file}: scheduler file not found (waited "
                                   f"{CONNECT_TIMEOUT:g} s)")
            client = Client(scheduler_file=scheduler_file, timeout=CONNECT_TIMEOUT,
                            set_as_default=False)
        elif scheduler:
            if scheduler.startswith("tls://"):
                _check_tls(scheduler)
            client = Client(scheduler, timeout=CONNECT_TIMEOUT, set_as_default=False)
        else:
            cluster = local_cluster(int(workers))
            client = Client(cluster, timeout=CONNECT_TIMEOUT, set_as_default=False)
            from .worker import ignore_sigint_plugin
            client.register_plugin(ignore_sigint_plugin())
    except ClusterError:
        raise
    except (OSError, TimeoutError, ValueError, TypeError) as e:
        if cluster is not None:
            cluster.close(timeout=CLOSE_TIMEOUT)
        where = scheduler_file or scheduler or "a local cluster"
        raise ClusterError(f"cannot connect to the Dask scheduler at {where}: "
                           f"{' '.join(str(e).split()) or type(e).__name__}") from None
    try:
        yield client
    finally:
        with contextlib.suppress(Exception):
            client.close(timeout=CLOSE_TIMEOUT)
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close(timeout=CLOSE_TIMEOUT)


def describe(client) -> dict:
    """Scheduler address and the workers (address -> host, threads) at this moment."""
    info = client.scheduler_info()
    return {"scheduler": info.get("address"),
            "workers": {a: {"host": w.get("host"), "nthreads": w.get("nthreads"),
                            "name": w.get("name")} for a, w in info.get("workers", {}).items()}}


def wait_for_workers(client, n=1, timeout=CONNECT_TIMEOUT):
    try:
        client.wait_for_workers(n, timeout=timeout)
    except (TimeoutError, OSError) as e:
        raise ClusterError(f"no Dask worker joined the scheduler within {timeout} s "
                           f"({type(e).__name__})") from None
