"""Connecting to Dask: an embedded LocalCluster of single-threaded worker processes on 127.0.0.1,
or an existing scheduler (address or scheduler file) with Dask's own security configuration
(distributed.comm.tls.* in the Dask config or DASK_DISTRIBUTED__COMM__TLS__* variables)."""
from __future__ import annotations

import contextlib
import json
import logging
import os
import time

# seconds to reach a scheduler, start the local cluster or see a first worker
# (RASTER_CONNECT_TIMEOUT, checked with the other variables in rasterizer.core.env)
from rasterizer.core.env import connect_timeout  # noqa: E402

CONNECT_TIMEOUT = connect_timeout()
CLOSE_TIMEOUT = 20


class ClusterError(Exception):
    """The cluster cannot be reached or started (a one-line message); `code` is the exit status
    the CLI gives it (2 for a malformed address or scheduler file, 1 otherwise)."""

    def __init__(self, message: str, code: int = 1):
        super().__init__(message)
        self.code = code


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
    # keep file blobs on every worker that fetched them (no replica reduction); no statistical
    # profiler (a thread sampling the task's stack every 10 ms, for a dashboard this cluster
    # does not serve) and no GIL-contention sampling: together ~10 % of a worker's CPU in a
    # batch of small scenes
    with dask.config.set({"distributed.scheduler.active-memory-manager.start": False,
                          "distributed.worker.profile.enabled": False,
                          "distributed.admin.system-monitor.gil.enabled": False}):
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


SCHEMES = ("tcp", "tls")
SCHEDULER_FILE_BYTES = 1 << 20      # a scheduler file is a small JSON object


def parse_address(address, source: str = "--scheduler") -> tuple[str, str, int]:
    """(scheme, host, port) of a scheduler address (tcp://host:port, tls://host:port or
    host:port; [v6]:port), or ClusterError naming `source` and what is allowed."""
    allowed = "expected tcp://HOST:PORT or tls://HOST:PORT"
    if not isinstance(address, str) or not address.strip():
        raise ClusterError(f"{source}: {allowed}, got {address!r}", code=2)
    text = address.strip()
    scheme, sep, rest = text.partition("://")
    if not sep:
        scheme, rest = "tcp", text
    if scheme not in SCHEMES:
        raise ClusterError(f"{source}: unsupported scheme {scheme + '://'!r} in {address!r}; "
                           f"{allowed}", code=2)
    host, colon, port = rest.rpartition(":")
    if host.startswith("[") and host.endswith("]"):
        host = host[1:-1]
    if not colon or not host or not port.isdigit() or not 1 <= int(port) <= 65535 or \
            any(c in host for c in "/ ?#@"):
        raise ClusterError(f"{source}: {allowed} (a host and a port from 1 to 65535), got "
                           f"{address!r}", code=2)
    return scheme, host, int(port)


def read_scheduler_file(path) -> str:
    """The address in a scheduler file (JSON with an "address" string), read through the checked
    reader; ClusterError naming the file otherwise."""
    from rasterizer.core.files import BadFile, read_checked
    deadline = time.monotonic() + CONNECT_TIMEOUT          # a scheduler starting meanwhile
    while not os.path.lexists(path) and time.monotonic() < deadline:
        time.sleep(0.1)
    try:
        data = read_checked(path, SCHEDULER_FILE_BYTES, "scheduler")
    except BadFile as e:
        waited = f" (waited {CONNECT_TIMEOUT:g} s)" if e.message.endswith("not found") else ""
        raise ClusterError(f"{path}: {e.message}{waited}") from None
    try:
        doc = json.loads(data.decode("utf-8"))
    except (ValueError, RecursionError):
        raise ClusterError(f"{path}: not a scheduler file (expected JSON such as "
                           '{"address": "tcp://host:8786", ...})', code=2) from None
    address = doc.get("address") if isinstance(doc, dict) else None
    if not isinstance(address, str):
        raise ClusterError(f"{path}: address: expected a string such as \"tcp://host:8786\", "
                           f"got {address!r}"[:300], code=2)
    parse_address(address, f"{path}: address")
    return address


def probe(address: str, where: str):
    """Fail fast where nothing can answer: an unknown host or a refused connection is a
    ClusterError at once (Dask would retry until its timeout); a silent host is given the
    connect timeout."""
    import socket
    _, host, port = parse_address(address)
    try:
        with socket.create_connection((host, port), timeout=CONNECT_TIMEOUT):
            pass
    except socket.gaierror as e:
        raise ClusterError(f"cannot connect to the Dask scheduler at {where}: unknown host "
                           f"{host!r} ({e.strerror or e})") from None
    except ConnectionRefusedError:
        raise ClusterError(f"cannot connect to the Dask scheduler at {where}: connection "
                           f"refused (nothing listens on {host}:{port})") from None
    except (socket.timeout, TimeoutError):
        raise ClusterError(f"cannot connect to the Dask scheduler at {where}: no answer from "
                           f"{host}:{port} within {CONNECT_TIMEOUT:g} s "
                           "(RASTER_CONNECT_TIMEOUT)") from None
    except OSError as e:
        raise ClusterError(f"cannot connect to the Dask scheduler at {where}: "
                           f"{e.strerror or e}") from None


def _discard(exc):
    """A Client whose constructor raised is still found by the garbage collector, whose
    Client.__del__ then tries to close it against a scheduler it never reached (a traceback and
    a wait of twice the timeout at exit): mark it closed and stop its event loop now."""
    from distributed import Client
    tb = exc.__traceback__
    while tb is not None:
        obj = tb.tb_frame.f_locals.get("self")
        if isinstance(obj, Client):
            with contextlib.suppress(Exception):
                obj.status = "closed"
            with contextlib.suppress(Exception):
                obj._loop_runner.stop()
            break
        tb = tb.tb_next


@contextlib.contextmanager
def connect(workers: int | None = None, scheduler: str | None = None,
            scheduler_file: str | None = None):
    """-> a distributed.Client: to `scheduler` (an address such as tcp://host:8786 or
    tls://host:8786) or the one in `scheduler_file`, else to a new LocalCluster of `workers`
    processes. The local cluster is shut down on exit, an existing one left running. Addresses
    and scheduler files are checked, and the scheduler probed, before a Client is made."""
    where = scheduler_file or scheduler or "a local cluster"
    if scheduler_file:
        scheduler = read_scheduler_file(scheduler_file)
    if scheduler:
        parse_address(scheduler)
        if scheduler.startswith("tls://"):
            _check_tls(scheduler)
        probe(scheduler, where)
    _quiet_logs()
    from distributed import Client
    cluster = None
    try:
        if scheduler:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT, set_as_default=False)
        else:
            cluster = local_cluster(int(workers))
            client = Client(cluster, timeout=CONNECT_TIMEOUT, set_as_default=False)
            from .worker import ignore_sigint_plugin
            client.register_plugin(ignore_sigint_plugin())
    except ClusterError:
        raise
    except (OSError, TimeoutError, ValueError, TypeError, AssertionError) as e:
        _discard(e)
        if cluster is not None:
            cluster.close(timeout=CLOSE_TIMEOUT)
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
