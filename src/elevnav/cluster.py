"""Ray, the optional engine of sweeps and distributed evaluation: connecting to it, in one place.

Without an address Ray starts inside this process on this machine's cores and stops with it;
with `auto` or `host:port` it joins a running cluster (`ray start --head` on one machine,
`ray start --address HOST:PORT` on the others; every machine needs elevnav installed and the
same authentication token, from `ray get-auth-token --generate` or `RAY_AUTH_TOKEN`, and the
run folders must be on storage they share). Ray is the `ray` extra:
`pip install "elevnav[ray]"`.
"""

from __future__ import annotations

import contextlib
import logging
import os
import socket
import time
from collections.abc import Iterator
from types import ModuleType

__all__ = ["require_ray", "connect", "reachable", "RAY_EXTRA"]

RAY_EXTRA = 'pip install "elevnav[ray]"'


def require_ray() -> ModuleType:
    """The `ray` module, or ImportError saying what to install."""
    try:
        import ray
    except ImportError:
        raise ImportError(
            f"sweeps and distributed evaluation run on Ray, which is not installed: {RAY_EXTRA}"
        ) from None
    return ray


def reachable(address: str, timeout: float = 10.0) -> None:
    """Fail fast, naming it, where `address` (`host:port`; `auto` is Ray's to find) does not
    answer: Ray itself would retry for minutes."""
    if address == "auto" or address.startswith("ray://"):
        return
    host, _, port = address.rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConnectionError(f"the Ray address {address!r} is not host:port (or auto)")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout):
            pass
    except OSError as err:
        raise ConnectionError(
            f"nothing answers at the Ray address {address!r} within {timeout:.0f} s ({err})"
        ) from None


@contextlib.contextmanager
def connect(address: str | None = None, num_cpus: int | None = None) -> Iterator[float]:
    """Ray for the block: a new local instance with `num_cpus` (default: every core) when
    `address` is None, else the cluster at `address`. Yields the seconds Ray took to start
    (or connect); a local instance stops at the end, a cluster is left running."""
    ray = require_ray()
    if ray.is_initialized():  # a caller (a notebook, a test) already connected: use that
        yield 0.0
        return
    t0 = time.perf_counter()
    kwargs = dict(
        include_dashboard=False,
        logging_level=logging.WARNING,
        log_to_driver=False,
        configure_logging=True,
    )
    if address is None:
        ray.init(address="local", num_cpus=num_cpus or os.cpu_count(), **kwargs)
    else:
        reachable(address)
        try:
            ray.init(address=address, **kwargs)
        except (ConnectionError, RuntimeError, ValueError) as err:
            raise ConnectionError(f"cannot join the Ray cluster at {address!r}: {err}") from None
    try:
        yield time.perf_counter() - t0
    finally:
        ray.shutdown()
