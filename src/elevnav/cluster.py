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
import time
from collections.abc import Iterator
from types import ModuleType

__all__ = ["require_ray", "connect", "RAY_EXTRA"]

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
        try:
            ray.init(address=address, **kwargs)
        except (ConnectionError, RuntimeError, ValueError) as err:
            raise ConnectionError(f"cannot join the Ray cluster at {address!r}: {err}") from None
    try:
        yield time.perf_counter() - t0
    finally:
        ray.shutdown()
