"""`elevnav bench`: what the world and training cost on this machine (`world`, `train`), the
world's figures beside a reference loop driving RVO2 through pyrvo (`pyrvo`, also the ORCA
oracle the tests compare against). Speed benchmarks live in the repository's `benchmarks/`,
the scripts behind every results table in `experiments/`."""

from __future__ import annotations

from pathlib import Path

__all__ = ["cpu_model"]


def cpu_model() -> str:
    """The CPU's model name as /proc/cpuinfo gives it (`unknown CPU` where it cannot tell):
    what every timing names beside it."""
    cpuinfo = Path("/proc/cpuinfo")
    info = cpuinfo.read_text() if cpuinfo.exists() else ""
    return next(
        (
            line.split(":", 1)[1].strip()
            for line in info.splitlines()
            if line.startswith("model name")
        ),
        "unknown CPU",
    )
