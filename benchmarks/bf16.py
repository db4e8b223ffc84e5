"""The fused SARL step in bfloat16 (`sgd = "fused"`) against float32 (`fused-fp32`), one
process alone and two processes at once, one thread each (batch 100, 8 humans). On a CPU
without native bfloat16 MKL emulates the bf16 products.

Run: python benchmarks/bf16.py
"""

from __future__ import annotations

import subprocess
import sys

from elevnav.nets.fused import native_bf16


def _child() -> None:
    from elevnav.bench.train import _sgd
    from elevnav.process import keep_freed_memory

    keep_freed_memory()
    r = _sgd("sarl", 1, 300, 0)
    print(f"{1e3 / r['sgd_steps_per_s[fused]']:.2f} {1e3 / r['sgd_steps_per_s[fused-fp32]']:.2f}")


def _run(n: int) -> list[str]:
    procs = [
        subprocess.Popen([sys.executable, __file__, "--child"], stdout=subprocess.PIPE, text=True)
        for _ in range(n)
    ]
    return [p.communicate()[0].strip() for p in procs]


def main() -> None:
    print(f"native bfloat16: {'yes' if native_bf16() else 'no'}")
    for n in (1, 2):
        for line in _run(n):
            bf16, fp32 = line.split()
            print(f"{n} process(es) at once: fused {bf16} ms, fused-fp32 {fp32} ms per step")


if __name__ == "__main__":
    _child() if sys.argv[1:] == ["--child"] else main()
