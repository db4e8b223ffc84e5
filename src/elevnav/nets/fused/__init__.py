"""SARL and NavFormer compiled: `FusedSGD` runs forward, backward, gradient clipping and SGD
with momentum of whole batches in one call; `FusedValue` runs the float32 forward pass (the
value policy's every decision). The same numba forward functions serve both.

Why: a training step is ~40 matrix products of a few MFLOP each plus ~100 small elementwise
operations; eager PyTorch pays 10-20 us of dispatch per operation and its float32 products
run at ~90 GFLOP/s here, so a step took 5-10 ms. Here the elementwise work is numba loops on
preallocated arrays, and the matrix products call MKL (the copy inside PyTorch's own library)
directly: `cblas_gemm_bf16bf16f32` (bfloat16 inputs, float32 accumulation and output, the
AMX units where the CPU has them) for the per-human layers, float32 `sgemm` for the thin ones
(7 inputs or 1 output). Weights, gradients and momentum stay float32 (mixed precision, as in
GPU training); only the matrix inputs are rounded to bfloat16. `bf16=False` (the config's
`sgd = "fused-fp32"`) makes every product float32.

Humans that are absent (mask 0) are dropped before the first layer: their rows contribute
nothing to the value or the gradient in the reference network, so the step is the same
function with less work. With `threads` > 1 a batch is split into that many parts whose
forward and backward passes run in parallel (numba's prange; a step has no room for finer
threading: MKL's own threads gain nothing on these small products), their gradients summed
in a fixed order, so the result depends on the number of parts and never on timing.
`tests/test_fused.py` checks loss, gradients, SGD steps and values against PyTorch.
"""

from __future__ import annotations

from elevnav.nets.fused.blas import _exp_nonpositive, native_bf16
from elevnav.nets.fused.optimiser import FUSED_NETWORKS, FusedSGD, FusedValue

__all__ = ["FusedSGD", "FusedValue", "FUSED_NETWORKS", "native_bf16", "_exp_nonpositive"]
