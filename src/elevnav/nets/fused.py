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

import ctypes
from collections import namedtuple
from pathlib import Path
from typing import Any

import llvmlite.binding as llvm
import numba
import numpy as np
import torch
from numba import prange, types
from numba.typed import List
from torch import nn

__all__ = ["FusedSGD", "FusedValue", "FUSED_NETWORKS", "native_bf16"]

FUSED_NETWORKS = ("SARL", "NavFormer")
"""The network classes with a fused pass."""

_LIB = Path(torch.__file__).parent / "lib" / "libtorch_cpu.so"
_BF16_GEMM = "cblas_gemm_bf16bf16f32"
_F32_GEMM = "sgemm_"
_MKL_THREADS_LOCAL = "MKL_Set_Num_Threads_Local"


def _has_mkl() -> bool:
    try:
        lib = ctypes.CDLL(str(_LIB))
        getattr(lib, _BF16_GEMM), getattr(lib, _F32_GEMM), getattr(lib, _MKL_THREADS_LOCAL)
    except (OSError, AttributeError):
        return False
    # Compiled code finds the symbols by name (so numba can cache it to disk).
    llvm.load_library_permanently(str(_LIB))
    return True


_MKL = _has_mkl()


def native_bf16() -> bool:
    """Whether this CPU multiplies bfloat16 natively (AMX-BF16 or AVX512-BF16). Without it
    MKL emulates the products of `sgd = "fused"`: measured on a 2-core Xeon without either,
    a SARL step took 12.2 ms against 7.9 ms in float32, and 32-36 ms each with two processes
    at once (float32: 8.9-9.7 ms; `python benchmarks/bf16.py`)."""
    try:
        flags = Path("/proc/cpuinfo").read_text()
    except OSError:
        return False
    return " amx_bf16" in flags or " avx512_bf16" in flags


# Pointers are passed as 64-bit integers (the same registers in the x86-64 ABI).
_i32, _f32, _ptr = types.int32, types.float32, types.int64
_gemm_bf16_c = types.ExternalFunction(
    _BF16_GEMM,
    types.void(_i32, _i32, _i32, _i32, _i32, _i32, _f32, _ptr, _i32, _ptr, _i32, _f32, _ptr, _i32),
)
_sgemm_c = types.ExternalFunction(_F32_GEMM, types.void(*[_ptr] * 13))
_mkl_threads_local = types.ExternalFunction(_MKL_THREADS_LOCAL, _i32(_i32))

_ROW_MAJOR, _NO_TRANS, _TRANS = 101, 111, 112
_N, _T = 78, 84  # 'N', 'T'

# Reassociation lets LLVM vectorise the reductions; no "nnan"/"ninf", the code relies on inf.
_JIT = dict(cache=True, error_model="numpy", fastmath={"reassoc", "contract", "nsz", "arcp"})


# ----------------------------------------------------------------------------------------------
# matrix products C = op(A) op(B) + beta C, row-major


@numba.njit(**_JIT)
def _mm_bf16(ta: bool, tb: bool, a: np.ndarray, b: np.ndarray, c: np.ndarray, beta: float) -> None:
    m, n = c.shape
    k = a.shape[0] if ta else a.shape[1]
    _gemm_bf16_c(
        _ROW_MAJOR,
        _TRANS if ta else _NO_TRANS,
        _TRANS if tb else _NO_TRANS,
        m,
        n,
        k,
        1.0,
        a.ctypes.data,
        a.shape[1],
        b.ctypes.data,
        b.shape[1],
        beta,
        c.ctypes.data,
        n,
    )


@numba.njit(**_JIT)
def _mm_f32(ta: bool, tb: bool, a: np.ndarray, b: np.ndarray, c: np.ndarray, beta: float) -> None:
    # Fortran sgemm is column-major: C^T = op(B)^T op(A)^T with the operands swapped.
    m, n = c.shape
    k = a.shape[0] if ta else a.shape[1]
    ints = np.array([n, m, k, b.shape[1], a.shape[1], n], np.int32)
    flts = np.array([1.0, beta], np.float32)
    chars = np.array([_T if tb else _N, _T if ta else _N], np.uint8)
    _sgemm_c(
        chars[0:].ctypes.data,
        chars[1:].ctypes.data,
        ints[0:].ctypes.data,
        ints[1:].ctypes.data,
        ints[2:].ctypes.data,
        flts[0:].ctypes.data,
        b.ctypes.data,
        ints[3:].ctypes.data,
        a.ctypes.data,
        ints[4:].ctypes.data,
        flts[1:].ctypes.data,
        c.ctypes.data,
        ints[5:].ctypes.data,
    )


@numba.njit(**_JIT)
def _bf16_bits(u: np.uint32) -> np.uint16:
    """The bfloat16 nearest (ties to even) to the float32 whose bits are u, as PyTorch's
    `.to(bfloat16)` rounds."""
    return np.uint16(
        (u + np.uint32(0x7FFF) + ((u >> np.uint32(16)) & np.uint32(1))) >> np.uint32(16)
    )


@numba.njit(**_JIT)
def _to_bf16(src: np.ndarray, dst: np.ndarray) -> None:
    """dst = src rounded to bfloat16 (stored as uint16)."""
    s = src.ravel().view(np.uint32)
    d = dst.ravel()
    for i in range(s.size):
        d[i] = _bf16_bits(s[i])


@numba.njit(**_JIT)
def _exp_nonpositive(x: np.ndarray) -> None:
    """x = exp(x) in place for x <= 0 (a softmax's shifted scores; below -87 it gives
    exp(-87) ~ 1e-38, nothing beside the 1 of the maximum). Written to vectorise, unlike a
    call of libm's expf per element: exp(x) = 2^k p(x - k ln 2), p Cephes' expf
    polynomial, 2^k added into the exponent bits. Relative error < 4e-7 (tested; numpy's
    float32 exp: 2e-7)."""
    n = x.size
    k = np.empty(n, np.int32)
    for i in range(n):
        v = max(x[i], np.float32(-87.0))
        kf = np.floor(v * np.float32(1.4426950408889634) + np.float32(0.5))
        r = v - kf * np.float32(0.693145751953125) - kf * np.float32(1.428606765330187e-06)
        q = np.float32(1.9875691500e-4)
        q = q * r + np.float32(1.3981999507e-3)
        q = q * r + np.float32(8.3334519073e-3)
        q = q * r + np.float32(4.1665795894e-2)
        q = q * r + np.float32(1.6666665459e-1)
        q = q * r + np.float32(5.0000001201e-1)
        x[i] = q * r * r + r + np.float32(1.0)
        k[i] = np.int32(kf) << 23
    bits = x.view(np.int32)
    for i in range(n):
        bits[i] += k[i]


# ----------------------------------------------------------------------------------------------
# layers. A dense layer is (W (out, in), its bfloat16 copy, bias (out,) or empty).


@numba.njit(**_JIT)
def _dense(
    x: np.ndarray,
    xb: np.ndarray,
    w: np.ndarray,
    wb: np.ndarray,
    bias: np.ndarray,
    y: np.ndarray,
    low: bool,
) -> None:
    """y = x W^T + bias; in bfloat16 (x's copy xb must be current) when `low`."""
    if low:
        _mm_bf16(False, True, xb, wb, y, 0.0)
    else:
        _mm_f32(False, True, x, w, y, 0.0)
    if bias.size:
        for r in range(y.shape[0]):
            for j in range(y.shape[1]):
                y[r, j] += bias[j]


@numba.njit(**_JIT)
def _dense_back(
    dy: np.ndarray,
    dyb: np.ndarray,
    x: np.ndarray,
    xb: np.ndarray,
    w: np.ndarray,
    wb: np.ndarray,
    dw: np.ndarray,
    dbias: np.ndarray,
    dx: np.ndarray,
    want_dx: bool,
    low: bool,
) -> None:
    """Accumulate dW += dy^T x and dbias += sum dy; dx = dy W when `want_dx`. With `low`,
    dyb must hold dy in bfloat16."""
    if low:
        _mm_bf16(True, False, dyb, xb, dw, 1.0)
        if want_dx:
            _mm_bf16(False, False, dyb, wb, dx, 0.0)
    else:
        _mm_f32(True, False, dy, x, dw, 1.0)
        if want_dx:
            _mm_f32(False, False, dy, w, dx, 0.0)
    if dbias.size:
        for r in range(dy.shape[0]):
            for j in range(dy.shape[1]):
                dbias[j] += dy[r, j]


@numba.njit(**_JIT)
def _dense_relu(
    x: np.ndarray,
    xb: np.ndarray,
    w: np.ndarray,
    wb: np.ndarray,
    bias: np.ndarray,
    z: np.ndarray,
    zb: np.ndarray,
    low: bool,
) -> None:
    """z = max(x W^T + bias, 0) and its bfloat16 copy zb."""
    _dense(x, xb, w, wb, bias[:0], z, low)
    _bias_relu(z, bias, zb)


@numba.njit(**_JIT)
def _bias_relu(z: np.ndarray, bias: np.ndarray, zb: np.ndarray) -> None:
    """z = max(z + bias, 0) in place (bias may be empty) and its bfloat16 copy zb (unless zb
    is empty)."""
    n = z.shape[1]
    copy = zb.size > 0
    zf = z.ravel()
    zu = zf.view(np.uint32)
    zbf = zb.ravel()
    for r in range(z.shape[0]):
        for j in range(n):
            i = r * n + j
            v = zf[i] + (bias[j] if bias.size else np.float32(0.0))
            zf[i] = max(v, np.float32(0.0))
            if copy:
                zbf[i] = _bf16_bits(zu[i])


@numba.njit(**_JIT)
def _relu_back(dz: np.ndarray, z: np.ndarray, da: np.ndarray, dab: np.ndarray) -> None:
    """da = dz where z > 0 (else 0), and its bfloat16 copy (unless dab is empty)."""
    for r in range(dz.shape[0]):
        for j in range(dz.shape[1]):
            da[r, j] = dz[r, j] if z[r, j] > 0 else np.float32(0.0)
    if dab.size:
        _to_bf16(da, dab)


@numba.njit(**_JIT)
def _spread(per_scene: np.ndarray, scene: np.ndarray, rows: np.ndarray) -> None:
    """rows[r] += per_scene[scene[r]]."""
    for r in range(rows.shape[0]):
        b = scene[r]
        for j in range(rows.shape[1]):
            rows[r, j] += per_scene[b, j]


@numba.njit(**_JIT)
def _pool(rows: np.ndarray, scene: np.ndarray, weight: np.ndarray, per_scene: np.ndarray) -> None:
    """per_scene[scene[r]] += weight[r] rows[r] (per_scene zeroed first)."""
    per_scene[:] = 0.0
    for r in range(rows.shape[0]):
        b = scene[r]
        for j in range(rows.shape[1]):
            per_scene[b, j] += weight[r] * rows[r, j]


@numba.njit(**_JIT)
def _gather(
    robot: np.ndarray, humans: np.ndarray, mask: np.ndarray, target: np.ndarray, idx: np.ndarray
) -> tuple[np.ndarray, ...]:
    """Rows `idx` of the memory: robots (B, 7), the present humans packed row after row
    (scene b's are rows first[b]:first[b + 1]) with their scene index, and the targets."""
    nb = idx.size
    first = np.empty(nb + 1, np.int64)
    first[0] = 0
    for b in range(nb):
        first[b + 1] = first[b] + np.count_nonzero(mask[idx[b]])
    rob = np.empty((nb, robot.shape[1]), np.float32)
    hum = np.empty((first[nb], humans.shape[2]), np.float32)
    scene = np.empty(first[nb], np.int64)
    tgt = np.empty(nb, np.float32)
    for b in range(nb):
        i = idx[b]
        rob[b] = robot[i]
        tgt[b] = target[i, 0]
        r = first[b]
        for h in range(humans.shape[1]):
            if mask[i, h] != 0:
                hum[r] = humans[i, h]
                scene[r] = b
                r += 1
    return rob, hum, scene, first, tgt


@numba.njit(**_JIT)
def _pair(rows: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """A float32 activation and room for its bfloat16 copy."""
    return np.empty((rows, width), np.float32), np.empty((rows, width), np.uint16)


@numba.njit(**_JIT)
def _head(x: np.ndarray, ws: Any, bs: Any, lay0: int) -> tuple[np.ndarray, ...]:
    """The final MLP (dense layers lay0..lay0 + 3, ReLU between) on x: its three hidden
    activations and the value (B, 1). It runs in float32: one row per scene makes it cheap,
    and in bfloat16 imitation learning (value targets up to 10, lr 0.01) diverged within 300
    steps where float32 did not."""
    nob = np.empty((0, 0), np.uint16)
    a1 = np.empty((x.shape[0], ws[lay0].shape[0]), np.float32)
    _dense_relu(x, nob, ws[lay0], ws[lay0], bs[lay0], a1, nob, False)
    a2 = np.empty((x.shape[0], ws[lay0 + 1].shape[0]), np.float32)
    _dense_relu(a1, nob, ws[lay0 + 1], ws[lay0 + 1], bs[lay0 + 1], a2, nob, False)
    a3 = np.empty((x.shape[0], ws[lay0 + 2].shape[0]), np.float32)
    _dense_relu(a2, nob, ws[lay0 + 2], ws[lay0 + 2], bs[lay0 + 2], a3, nob, False)
    v = np.empty((x.shape[0], 1), np.float32)
    _dense(a3, nob, ws[lay0 + 3], ws[lay0 + 3], bs[lay0 + 3], v, False)
    return a1, a2, a3, v


@numba.njit(**_JIT)
def _head_back(
    x: np.ndarray,
    ws: Any,
    lay0: int,
    acts: tuple[np.ndarray, ...],
    dws: Any,
    dbs: Any,
    dv: np.ndarray,
) -> np.ndarray:
    """Backward of `_head`: accumulates its layers' gradients; returns dx."""
    nob = np.empty((0, 0), np.uint16)
    dz = dv
    for k in range(3, -1, -1):
        inp = acts[k - 1] if k > 0 else x
        dx = np.empty(inp.shape, np.float32)
        _dense_back(
            dz,
            nob,
            inp,
            nob,
            ws[lay0 + k],
            ws[lay0 + k],
            dws[lay0 + k],
            dbs[lay0 + k],
            dx,
            True,
            False,
        )
        if k > 0:
            dz = np.empty(inp.shape, np.float32)
            _relu_back(dx, inp, dz, nob)
        else:
            dz = dx
    return dz


@numba.njit(**_JIT)
def _squared_error(v: np.ndarray, tgt: np.ndarray, total: int) -> tuple[float, np.ndarray]:
    """Summed squared error of v (B, 1) against tgt (B,), and the gradient wrt v of the mean
    squared error over `total` rows of which these are a part."""
    dv = np.empty((v.shape[0], 1), np.float32)
    sq = 0.0
    for b in range(v.shape[0]):
        d = v[b, 0] - tgt[b]
        sq += d * d
        dv[b, 0] = 2.0 * d / total
    return sq, dv


@numba.njit(**_JIT)
def _scene_softmax(s: np.ndarray, first: np.ndarray) -> np.ndarray:
    """Softmax of scores s (R,) over each scene's rows first[b]:first[b + 1]."""
    p = np.empty(s.size, np.float32)
    for b in range(first.size - 1):
        lo, hi = first[b], first[b + 1]
        if hi > lo:
            top = s[lo:hi].max()
            for r in range(lo, hi):
                p[r] = s[r] - top
    _exp_nonpositive(p)
    for b in range(first.size - 1):
        lo, hi = first[b], first[b + 1]
        inv = np.float32(1.0) / p[lo:hi].sum()
        for r in range(lo, hi):
            p[r] *= inv
    return p


@numba.njit(**_JIT)
def _per_row_inverse_count(scene: np.ndarray, first: np.ndarray) -> np.ndarray:
    """1 / (humans in the row's scene), row by row."""
    inv = np.empty(scene.size, np.float32)
    for r in range(scene.size):
        inv[r] = 1.0 / (first[scene[r] + 1] - first[scene[r]])
    return inv


@numba.njit(**_JIT)
def _clip_and_step(
    theta: np.ndarray,
    grad: np.ndarray,
    mom: np.ndarray,
    lr: float,
    momentum: float,
    started: bool,
    clip: float,
) -> None:
    """torch's clip_grad_norm_ (when clip > 0) then torch.optim.SGD with momentum."""
    if clip > 0:
        total = 0.0
        for i in range(grad.size):
            total += np.float64(grad[i]) * grad[i]
        coef = clip / (np.sqrt(total) + 1e-6)
        if coef < 1.0:
            for i in range(grad.size):
                grad[i] = np.float32(grad[i] * np.float32(coef))
    for i in range(grad.size):
        if started:
            mom[i] = np.float32(momentum) * mom[i] + grad[i]
        else:
            mom[i] = grad[i]
        theta[i] -= np.float32(lr) * mom[i]


# ----------------------------------------------------------------------------------------------
# SARL. Layers (Linear modules in order): 0 mlp1.robot, 1 mlp1.human, 2 mlp1.rest,
# 3-4 mlp2, 5 attention_e, 6 attention_mean, 7-8 attention, 9-12 mlp3.

SarlPass = namedtuple("SarlPass", "z0 z0b e eb h1 h1b hf q qb q2 q2b p inv mean meanb x3 head")


@numba.njit(**_JIT)
def _split_dense_relu(
    xs: np.ndarray,
    xsb: np.ndarray,
    ks: int,
    xr: np.ndarray,
    xrb: np.ndarray,
    kr: int,
    scene: np.ndarray,
    ws: Any,
    wbs: Any,
    bs: Any,
    low: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """relu(W [row, its scene's vector] + b) per row, the layer written as its two halves:
    dense layer kr on the rows xr, dense layer ks once per scene on xs, added; the result
    and its bfloat16 copy."""
    ys = np.empty((xs.shape[0], ws[ks].shape[0]), np.float32)
    _dense(xs, xsb, ws[ks], wbs[ks], bs[ks], ys, low)
    z, zb = _pair(xr.shape[0], ws[kr].shape[0])
    _dense(xr, xrb, ws[kr], wbs[kr], bs[kr], z, low)
    _spread(ys, scene, z)
    _bias_relu(z, bs[kr][:0], zb)
    return z, zb


@numba.njit(**_JIT)
def _split_dense_relu_back(
    dz: np.ndarray,
    z: np.ndarray,
    xs: np.ndarray,
    xsb: np.ndarray,
    ks: int,
    xr: np.ndarray,
    xrb: np.ndarray,
    kr: int,
    scene: np.ndarray,
    ws: Any,
    wbs: Any,
    dws: Any,
    dbs: Any,
    low: bool,
    want_dx: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """Backward of `_split_dense_relu` from dz (wrt its output z): accumulates both layers'
    gradients; returns (d xs, d xr), filled when `want_dx`."""
    da = np.empty(z.shape, np.float32)
    dab = np.empty(z.shape if low else (0, 0), np.uint16)
    _relu_back(dz, z, da, dab)
    dxr = np.empty(xr.shape, np.float32)
    _dense_back(da, dab, xr, xrb, ws[kr], wbs[kr], dws[kr], dbs[kr], dxr, want_dx, low)
    das, dasb = _pair(xs.shape[0], da.shape[1])
    _pool(da, scene, np.ones(da.shape[0], np.float32), das)
    _to_bf16(das, dasb)
    dxs = np.empty(xs.shape, np.float32)
    _dense_back(das, dasb, xs, xsb, ws[ks], wbs[ks], dws[ks], dbs[ks], dxs, want_dx, low)
    return dxs, dxr


@numba.njit(**_JIT)
def _embed(
    ws: Any, wbs: Any, bs: Any, rob: np.ndarray, hum: np.ndarray, scene: np.ndarray, low: bool
) -> tuple[np.ndarray, ...]:
    """The per-human joint MLP both networks open with (layers 0-2: its first layer split
    into a robot part computed once per scene and a human part): z0, e and their copies."""
    nob = np.empty((0, 0), np.uint16)
    z0, z0b = _split_dense_relu(rob, nob, 0, hum, nob, 1, scene, ws, wbs, bs, False)
    e, eb = _pair(hum.shape[0], ws[2].shape[0])
    _dense_relu(z0, z0b, ws[2], wbs[2], bs[2], e, eb, low)
    return z0, z0b, e, eb


@numba.njit(**_JIT)
def _sarl_forward(
    ws: Any,
    wbs: Any,
    bs: Any,
    rob: np.ndarray,
    hum: np.ndarray,
    scene: np.ndarray,
    first: np.ndarray,
    low: bool,
) -> SarlPass:
    """SARL on packed rows (scene b's humans are hum[first[b]:first[b + 1]]); the value is
    `.head[3]`. Per-human products in bfloat16 when `low`."""
    nb, n = rob.shape[0], hum.shape[0]
    z0, z0b, e, eb = _embed(ws, wbs, bs, rob, hum, scene, low)
    h1, h1b = _pair(n, ws[3].shape[0])
    _dense_relu(e, eb, ws[3], wbs[3], bs[3], h1, h1b, low)
    hf = np.empty((n, ws[4].shape[0]), np.float32)
    _dense(h1, h1b, ws[4], wbs[4], bs[4], hf, low)
    # attention scores from [e_i, mean e] and their softmax over each scene's humans
    inv = _per_row_inverse_count(scene, first)
    mean, meanb = _pair(nb, e.shape[1])
    _pool(e, scene, inv, mean)
    _to_bf16(mean, meanb)
    q, qb = _split_dense_relu(mean, meanb, 6, e, eb, 5, scene, ws, wbs, bs, low)
    q2, q2b = _pair(n, ws[7].shape[0])
    _dense_relu(q, qb, ws[7], wbs[7], bs[7], q2, q2b, low)
    s = np.empty((n, 1), np.float32)
    _dense(q2, q2b, ws[8], wbs[8], bs[8], s, False)
    p = _scene_softmax(s[:, 0], first)
    k = rob.shape[1]
    x3 = np.empty((nb, k + hf.shape[1]), np.float32)
    x3[:, :k] = rob
    crowd = np.empty((nb, hf.shape[1]), np.float32)
    _pool(hf, scene, p, crowd)
    x3[:, k:] = crowd
    return SarlPass(
        z0, z0b, e, eb, h1, h1b, hf, q, qb, q2, q2b, p, inv, mean, meanb, x3, _head(x3, ws, bs, 9)
    )


@numba.njit(**_JIT)
def _sarl_backward(
    ws: Any,
    wbs: Any,
    dws: Any,
    dbs: Any,
    rob: np.ndarray,
    hum: np.ndarray,
    scene: np.ndarray,
    first: np.ndarray,
    low: bool,
    f: SarlPass,
    dv: np.ndarray,
) -> None:
    """Accumulate every layer's gradient of the loss whose gradient wrt the value is dv."""
    nb, n = rob.shape[0], hum.shape[0]
    nob = np.empty((0, 0), np.uint16)
    dx3 = _head_back(f.x3, ws, 9, f.head, dws, dbs, dv)
    dh = f.hf.shape[1]
    k = rob.shape[1]
    dhf, dhfb = _pair(n, dh)
    ds = np.empty((n, 1), np.float32)
    for b in range(nb):
        lo, hi = first[b], first[b + 1]
        dot = np.float32(0.0)
        for r in range(lo, hi):
            acc = np.float32(0.0)
            for j in range(dh):
                dhf[r, j] = f.p[r] * dx3[b, k + j]
                acc += f.hf[r, j] * dx3[b, k + j]
            ds[r, 0] = acc
            dot += f.p[r] * acc
        for r in range(lo, hi):
            ds[r, 0] = f.p[r] * (ds[r, 0] - dot)
    _to_bf16(dhf, dhfb)
    dq2 = np.empty(f.q2.shape, np.float32)
    _dense_back(ds, nob, f.q2, f.q2b, ws[8], wbs[8], dws[8], dbs[8], dq2, True, False)
    da4, da4b = _pair(n, dq2.shape[1])
    _relu_back(dq2, f.q2, da4, da4b)
    dq = np.empty(f.q.shape, np.float32)
    _dense_back(da4, da4b, f.q, f.qb, ws[7], wbs[7], dws[7], dbs[7], dq, True, low)
    dmean, de = _split_dense_relu_back(
        dq, f.q, f.mean, f.meanb, 6, f.e, f.eb, 5, scene, ws, wbs, dws, dbs, low, True
    )
    for r in range(n):
        for j in range(de.shape[1]):
            de[r, j] += f.inv[r] * dmean[scene[r], j]
    dh1 = np.empty(f.h1.shape, np.float32)
    _dense_back(dhf, dhfb, f.h1, f.h1b, ws[4], wbs[4], dws[4], dbs[4], dh1, True, low)
    da2, da2b = _pair(n, dh1.shape[1])
    _relu_back(dh1, f.h1, da2, da2b)
    de2 = np.empty(f.e.shape, np.float32)
    _dense_back(da2, da2b, f.e, f.eb, ws[3], wbs[3], dws[3], dbs[3], de2, True, low)
    de += de2
    _embed_back(ws, wbs, dws, dbs, rob, hum, scene, low, f.z0, f.z0b, f.e, de)


@numba.njit(**_JIT)
def _embed_back(
    ws: Any,
    wbs: Any,
    dws: Any,
    dbs: Any,
    rob: np.ndarray,
    hum: np.ndarray,
    scene: np.ndarray,
    low: bool,
    z0: np.ndarray,
    z0b: np.ndarray,
    e: np.ndarray,
    de: np.ndarray,
) -> None:
    """Backward of the per-human joint MLP (layers 0-2: robot, human, second layer) that
    both networks open with, from de (the gradient wrt its output e)."""
    nob = np.empty((0, 0), np.uint16)
    da1, da1b = _pair(e.shape[0], e.shape[1])
    _relu_back(de, e, da1, da1b)
    dz0 = np.empty(z0.shape, np.float32)
    _dense_back(da1, da1b, z0, z0b, ws[2], wbs[2], dws[2], dbs[2], dz0, True, low)
    _split_dense_relu_back(
        dz0, z0, rob, nob, 0, hum, nob, 1, scene, ws, wbs, dws, dbs, False, False
    )


# ----------------------------------------------------------------------------------------------
# NavFormer

_LN_EPS = 1e-5  # nn.LayerNorm's default


@numba.njit(**_JIT)
def _layer_norm(
    x: np.ndarray,
    g: np.ndarray,
    beta: np.ndarray,
    y: np.ndarray,
    yb: np.ndarray,
    xhat: np.ndarray,
    rstd: np.ndarray,
) -> None:
    """y = LayerNorm(x) row by row (biased variance, as torch), its bfloat16 copy, and the
    normalised rows and 1 / std the backward needs."""
    d = x.shape[1]
    for r in range(x.shape[0]):
        mu = np.float32(0.0)
        for j in range(d):
            mu += x[r, j]
        mu /= np.float32(d)
        var = np.float32(0.0)
        for j in range(d):
            var += (x[r, j] - mu) * (x[r, j] - mu)
        rs = np.float32(1.0) / np.sqrt(var / np.float32(d) + np.float32(_LN_EPS))
        rstd[r] = rs
        for j in range(d):
            xhat[r, j] = (x[r, j] - mu) * rs
            y[r, j] = xhat[r, j] * g[j] + beta[j]
    _to_bf16(y, yb)


@numba.njit(**_JIT)
def _layer_norm_back(
    dy: np.ndarray,
    xhat: np.ndarray,
    rstd: np.ndarray,
    g: np.ndarray,
    dg: np.ndarray,
    dbeta: np.ndarray,
    dx: np.ndarray,
) -> None:
    """Accumulate dg, dbeta; dx = d LayerNorm / dx applied to dy."""
    d = dy.shape[1]
    for r in range(dy.shape[0]):
        m1 = np.float32(0.0)
        m2 = np.float32(0.0)
        for j in range(d):
            dg[j] += dy[r, j] * xhat[r, j]
            dbeta[j] += dy[r, j]
            t = dy[r, j] * g[j]
            m1 += t
            m2 += t * xhat[r, j]
        m1 /= np.float32(d)
        m2 /= np.float32(d)
        for j in range(d):
            dx[r, j] = rstd[r] * (dy[r, j] * g[j] - m1 - xhat[r, j] * m2)


@numba.njit(**_JIT)
def _attend(
    qkv: np.ndarray,
    scene: np.ndarray,
    first: np.ndarray,
    heads: int,
    attn: np.ndarray,
    mixed: np.ndarray,
    mixedb: np.ndarray,
) -> None:
    """Multi-head self-attention of each scene's tokens among themselves: qkv (R, 3 d) holds
    q, k, v (heads side by side); attn (heads, R, n_max) receives row r's weights over its
    scene's tokens, mixed (R, d) the attended values."""
    d = mixed.shape[1]
    dh = d // heads
    scale = np.float32(1.0 / np.sqrt(dh))
    mixed[:] = 0.0
    attn[:] = 0.0
    for r in range(qkv.shape[0]):
        lo, hi = first[scene[r]], first[scene[r] + 1]
        q = qkv[r, :d]
        for h in range(heads):
            qh = q[h * dh : (h + 1) * dh]
            a = attn[h, r]
            for c in range(hi - lo):
                kh = qkv[lo + c, d + h * dh : d + (h + 1) * dh]
                acc = np.float32(0.0)
                for j in range(dh):
                    acc += qh[j] * kh[j]
                a[c] = acc * scale
            top = a[: hi - lo].max()
            for c in range(hi - lo):
                a[c] -= top
    _exp_nonpositive(attn.ravel())
    for r in range(qkv.shape[0]):
        lo, hi = first[scene[r]], first[scene[r] + 1]
        out = mixed[r]
        for h in range(heads):
            a = attn[h, r]
            inv = np.float32(1.0) / a[: hi - lo].sum()
            oh = out[h * dh : (h + 1) * dh]
            for c in range(hi - lo):
                a[c] *= inv
                vh = qkv[lo + c, 2 * d + h * dh : 2 * d + (h + 1) * dh]
                for j in range(dh):
                    oh[j] += a[c] * vh[j]
    _to_bf16(mixed, mixedb)


@numba.njit(**_JIT)
def _attend_back(
    dmixed: np.ndarray,
    qkv: np.ndarray,
    scene: np.ndarray,
    first: np.ndarray,
    heads: int,
    attn: np.ndarray,
    dqkv: np.ndarray,
    dqkvb: np.ndarray,
) -> None:
    """dqkv from dmixed through `_attend` (and its bfloat16 copy)."""
    d = dmixed.shape[1]
    dh = d // heads
    scale = np.float32(1.0 / np.sqrt(dh))
    dqkv[:] = 0.0
    ds = np.empty(attn.shape[2], np.float32)
    for r in range(qkv.shape[0]):
        lo, hi = first[scene[r]], first[scene[r] + 1]
        for h in range(heads):
            a = attn[h, r]
            g = dmixed[r, h * dh : (h + 1) * dh]
            qh = qkv[r, h * dh : (h + 1) * dh]
            dqh = dqkv[r, h * dh : (h + 1) * dh]
            dot = np.float32(0.0)
            for c in range(hi - lo):
                vh = qkv[lo + c, 2 * d + h * dh : 2 * d + (h + 1) * dh]
                dvh = dqkv[lo + c, 2 * d + h * dh : 2 * d + (h + 1) * dh]
                acc = np.float32(0.0)
                for j in range(dh):
                    acc += g[j] * vh[j]
                    dvh[j] += a[c] * g[j]
                ds[c] = acc
                dot += a[c] * acc
            for c in range(hi - lo):
                gs = a[c] * (ds[c] - dot) * scale
                kh = qkv[lo + c, d + h * dh : d + (h + 1) * dh]
                dkh = dqkv[lo + c, d + h * dh : d + (h + 1) * dh]
                for j in range(dh):
                    dqh[j] += gs * kh[j]
                    dkh[j] += gs * qh[j]
    _to_bf16(dqkv, dqkvb)


@numba.njit(**_JIT)
def _channel_pool(
    c: np.ndarray, e: np.ndarray, first: np.ndarray, w: np.ndarray, crowd: np.ndarray
) -> None:
    """w = softmax of c over each scene's humans, channel by channel; crowd = sum w * e."""
    d = c.shape[1]
    top = np.empty(d, np.float32)
    tot = np.empty(d, np.float32)
    for b in range(crowd.shape[0]):
        lo, hi = first[b], first[b + 1]
        if hi == lo:
            continue
        top[:] = c[lo]
        for r in range(lo + 1, hi):
            for j in range(d):
                top[j] = max(top[j], c[r, j])
        for r in range(lo, hi):
            for j in range(d):
                w[r, j] = c[r, j] - top[j]
    _exp_nonpositive(w.ravel())
    for b in range(crowd.shape[0]):
        lo, hi = first[b], first[b + 1]
        crowd[b] = 0.0
        tot[:] = 0.0
        for r in range(lo, hi):
            for j in range(d):
                tot[j] += w[r, j]
        for j in range(d):
            tot[j] = np.float32(1.0) / tot[j]
        for r in range(lo, hi):
            for j in range(d):
                w[r, j] *= tot[j]
                crowd[b, j] += w[r, j] * e[r, j]


@numba.njit(**_JIT)
def _channel_pool_back(
    dcrowd: np.ndarray,
    e: np.ndarray,
    w: np.ndarray,
    first: np.ndarray,
    de: np.ndarray,
    dc: np.ndarray,
    dcb: np.ndarray,
) -> None:
    """de (set) and dc (and its bfloat16 copy) from dcrowd through `_channel_pool`."""
    d = e.shape[1]
    dot = np.empty(d, np.float32)
    for b in range(dcrowd.shape[0]):
        lo, hi = first[b], first[b + 1]
        dot[:] = 0.0
        for r in range(lo, hi):
            for j in range(d):
                dot[j] += w[r, j] * dcrowd[b, j] * e[r, j]
        for r in range(lo, hi):
            for j in range(d):
                de[r, j] = dcrowd[b, j] * w[r, j]
                dc[r, j] = w[r, j] * (dcrowd[b, j] * e[r, j] - dot[j])
    _to_bf16(dc, dcb)


NavPass = namedtuple(
    "NavPass", "z0 z0b e eb qkv attn mix mixb x1 x1b xh1 rs1 f1 f1b z zb xh2 rs2 w x3 head"
)


@numba.njit(**_JIT)
def _navformer_forward(
    ws: Any,
    wbs: Any,
    bs: Any,
    norms: Any,
    rob: np.ndarray,
    hum: np.ndarray,
    scene: np.ndarray,
    first: np.ndarray,
    heads: int,
    low: bool,
) -> NavPass:
    """NavFormer (one encoder layer) on packed rows; the value is `.head[3]`. Layers:
    0-2 embed, 3 qkv, 4 out, 5-6 feed-forward, 7 channel_weights, 8-11 head; norms: norm1
    (weight, bias), norm2 (weight, bias)."""
    nb = rob.shape[0]
    z0, z0b, e, eb = _embed(ws, wbs, bs, rob, hum, scene, low)
    n, d = e.shape
    qkv = np.empty((n, ws[3].shape[0]), np.float32)
    _dense(e, eb, ws[3], wbs[3], bs[3], qkv, low)
    most = 0
    for b in range(nb):
        most = max(most, first[b + 1] - first[b])
    attn = np.empty((heads, n, most), np.float32)
    mix, mixb = _pair(n, d)
    _attend(qkv, scene, first, heads, attn, mix, mixb)
    t = np.empty((n, d), np.float32)
    _dense(mix, mixb, ws[4], wbs[4], bs[4], t, low)
    t += e
    x1, x1b = _pair(n, d)
    xh1, rs1 = np.empty((n, d), np.float32), np.empty(n, np.float32)
    _layer_norm(t, norms[0], norms[1], x1, x1b, xh1, rs1)
    f1, f1b = _pair(n, ws[5].shape[0])
    _dense_relu(x1, x1b, ws[5], wbs[5], bs[5], f1, f1b, low)
    _dense(f1, f1b, ws[6], wbs[6], bs[6], t, low)
    t += x1
    z, zb = _pair(n, d)
    xh2, rs2 = np.empty((n, d), np.float32), np.empty(n, np.float32)
    _layer_norm(t, norms[2], norms[3], z, zb, xh2, rs2)
    c = np.empty((n, d), np.float32)
    _dense(z, zb, ws[7], wbs[7], bs[7], c, low)
    w = np.empty((n, d), np.float32)
    crowd = np.empty((nb, d), np.float32)
    _channel_pool(c, e, first, w, crowd)
    k = rob.shape[1]
    x3 = np.empty((nb, k + d), np.float32)
    x3[:, :k] = rob
    x3[:, k:] = crowd
    return NavPass(
        z0,
        z0b,
        e,
        eb,
        qkv,
        attn,
        mix,
        mixb,
        x1,
        x1b,
        xh1,
        rs1,
        f1,
        f1b,
        z,
        zb,
        xh2,
        rs2,
        w,
        x3,
        _head(x3, ws, bs, 8),
    )


@numba.njit(**_JIT)
def _navformer_backward(
    ws: Any,
    wbs: Any,
    dws: Any,
    dbs: Any,
    norms: Any,
    dnorms: Any,
    rob: np.ndarray,
    hum: np.ndarray,
    scene: np.ndarray,
    first: np.ndarray,
    heads: int,
    low: bool,
    f: NavPass,
    dv: np.ndarray,
) -> None:
    """Accumulate every parameter's gradient of the loss whose gradient wrt the value is dv."""
    dx3 = _head_back(f.x3, ws, 8, f.head, dws, dbs, dv)
    n, d = f.e.shape
    de = np.empty((n, d), np.float32)
    dc, dcb = _pair(n, d)
    _channel_pool_back(dx3[:, dx3.shape[1] - d :], f.e, f.w, first, de, dc, dcb)
    dz = np.empty((n, d), np.float32)
    _dense_back(dc, dcb, f.z, f.zb, ws[7], wbs[7], dws[7], dbs[7], dz, True, low)
    dt2, dt2b = _pair(n, d)
    _layer_norm_back(dz, f.xh2, f.rs2, norms[2], dnorms[2], dnorms[3], dt2)
    _to_bf16(dt2, dt2b)
    df1 = np.empty(f.f1.shape, np.float32)
    _dense_back(dt2, dt2b, f.f1, f.f1b, ws[6], wbs[6], dws[6], dbs[6], df1, True, low)
    dg1, dg1b = _pair(n, df1.shape[1])
    _relu_back(df1, f.f1, dg1, dg1b)
    dx1 = np.empty((n, d), np.float32)
    _dense_back(dg1, dg1b, f.x1, f.x1b, ws[5], wbs[5], dws[5], dbs[5], dx1, True, low)
    dx1 += dt2
    dt1, dt1b = _pair(n, d)
    _layer_norm_back(dx1, f.xh1, f.rs1, norms[0], dnorms[0], dnorms[1], dt1)
    _to_bf16(dt1, dt1b)
    dmix = np.empty((n, d), np.float32)
    _dense_back(dt1, dt1b, f.mix, f.mixb, ws[4], wbs[4], dws[4], dbs[4], dmix, True, low)
    de += dt1
    dqkv, dqkvb = _pair(n, f.qkv.shape[1])
    _attend_back(dmix, f.qkv, scene, first, heads, f.attn, dqkv, dqkvb)
    de2 = np.empty((n, d), np.float32)
    _dense_back(dqkv, dqkvb, f.e, f.eb, ws[3], wbs[3], dws[3], dbs[3], de2, True, low)
    de += de2
    _embed_back(ws, wbs, dws, dbs, rob, hum, scene, low, f.z0, f.z0b, f.e, de)


# ----------------------------------------------------------------------------------------------
# the compiled entry points: a batch of SGD steps, a batch of values. Parameter tables are typed
# lists of arrays (weights (out, in), biases, LayerNorm weights and biases), views of flat
# vectors in training.


@numba.njit(**_JIT)
def _matrices(flat: np.ndarray, layout: np.ndarray) -> List:
    """Views of `flat`: matrix k is flat[o:o + r c] as (r, c), with (o, r, c) = layout[k]."""
    out = List()
    for k in range(layout.shape[0]):
        o, r, c = layout[k, 0], layout[k, 1], layout[k, 2]
        out.append(flat[o : o + r * c].reshape(r, c))
    return out


@numba.njit(**_JIT)
def _vectors(flat: np.ndarray, layout: np.ndarray) -> List:
    """Views of `flat`: vector k is flat[o:o + n], with (o, n) = layout[k]."""
    out = List()
    for k in range(layout.shape[0]):
        out.append(flat[layout[k, 0] : layout[k, 0] + layout[k, 1]])
    return out


@numba.njit(**_JIT)
def _loss_and_grad(
    ws: Any,
    wbs: Any,
    bs: Any,
    dws: Any,
    dbs: Any,
    norms: Any,
    dnorms: Any,
    rob: np.ndarray,
    hum: np.ndarray,
    scene: np.ndarray,
    first: np.ndarray,
    tgt: np.ndarray,
    total: int,
    heads: int,
    low: bool,
) -> float:
    """Forward pass of SARL (heads = 0) or NavFormer on packed rows, then the backward pass
    of the mean squared error over `total` rows (these rows are a part of them), accumulated
    into the gradient tables; the summed squared error of these rows."""
    if heads == 0:
        f = _sarl_forward(ws, wbs, bs, rob, hum, scene, first, low)
        sq, dv = _squared_error(f.head[3], tgt, total)
        _sarl_backward(ws, wbs, dws, dbs, rob, hum, scene, first, low, f, dv)
    else:
        g = _navformer_forward(ws, wbs, bs, norms, rob, hum, scene, first, heads, low)
        sq, dv = _squared_error(g.head[3], tgt, total)
        _navformer_backward(
            ws, wbs, dws, dbs, norms, dnorms, rob, hum, scene, first, heads, low, g, dv
        )
    return sq


@numba.njit(parallel=True, **_JIT)
def _fit(
    theta: np.ndarray,
    theta_b: np.ndarray,
    grads: np.ndarray,
    mom: np.ndarray,
    layout_w: np.ndarray,
    layout_b: np.ndarray,
    layout_n: np.ndarray,
    robot: np.ndarray,
    humans: np.ndarray,
    mask: np.ndarray,
    target: np.ndarray,
    batches: np.ndarray,
    lr: float,
    momentum: float,
    started: bool,
    clip: float,
    low: bool,
    heads: int,
) -> np.ndarray:
    """One SGD step per row of `batches` (memory indices); the losses. Each batch is split
    into len(grads) parts whose gradients are computed in parallel, then summed in order."""
    parts, nb = grads.shape[0], batches.shape[1]
    losses = np.empty(batches.shape[0], np.float64)
    for step in range(batches.shape[0]):
        _to_bf16(theta, theta_b)
        sq = np.zeros(parts)
        for p in prange(parts):
            before = _mkl_threads_local(1)  # MKL inside these threads runs on its caller
            grads[p] = 0.0
            idx = batches[step, p * nb // parts : (p + 1) * nb // parts]
            rob, hum, scene, first, tgt = _gather(robot, humans, mask, target, idx)
            sq[p] = _loss_and_grad(
                _matrices(theta, layout_w),
                _matrices(theta_b, layout_w),
                _vectors(theta, layout_b),
                _matrices(grads[p], layout_w),
                _vectors(grads[p], layout_b),
                _vectors(theta, layout_n),
                _vectors(grads[p], layout_n),
                rob,
                hum,
                scene,
                first,
                tgt,
                nb,
                heads,
                low,
            )
            _mkl_threads_local(before)
        for p in range(1, parts):
            grads[0] += grads[p]
        losses[step] = sq.sum() / nb
        _clip_and_step(theta, grads[0], mom, lr, momentum, started or step > 0, clip)
    return losses


@numba.njit(**_JIT)
def _values(
    ws: Any,
    wbs: Any,
    bs: Any,
    norms: Any,
    robot: np.ndarray,
    humans: np.ndarray,
    mask: np.ndarray,
    heads: int,
) -> np.ndarray:
    """V (B,) of SARL (heads = 0) or NavFormer in float32."""
    rob, hum, scene, first, _ = _gather(
        robot, humans, mask, np.zeros((robot.shape[0], 1)), np.arange(robot.shape[0])
    )
    if heads == 0:
        return _sarl_forward(ws, wbs, bs, rob, hum, scene, first, False).head[3][:, 0]
    return _navformer_forward(ws, wbs, bs, norms, rob, hum, scene, first, heads, False).head[3][
        :, 0
    ]


# ----------------------------------------------------------------------------------------------
# the optimizer


def _heads(net: nn.Module) -> int:
    """NavFormer's attention heads; 0 for SARL. Raises for a network without a fused pass."""
    kind = type(net).__name__
    if not _MKL:
        raise RuntimeError('this PyTorch has no MKL bfloat16 product: use sgd = "autograd"')
    if kind not in FUSED_NETWORKS:
        raise ValueError(f'no fused step for {kind}; use sgd = "autograd"')
    encoder: Any = getattr(net, "encoder", [])
    heads = 0 if kind == "SARL" else encoder[0].heads if len(encoder) == 1 else -1
    # The compiled passes walk the default layer table: any other size or layer count is
    # refused here (FusedValue.supports says no, and the policy traces the network instead).
    robot_in = getattr(net, "robot_in", 7)
    with torch.device("meta"):  # shapes only: no memory, no draw from torch's generator
        default = (
            type(net)(robot_in=robot_in)
            if kind == "SARL"
            else type(net)(heads=heads, robot_in=robot_in)
            if heads > 0
            else None
        )
    shapes = [(name, tuple(p.shape)) for name, p in net.named_parameters()]
    if default is None or shapes != [
        (name, tuple(p.shape)) for name, p in default.named_parameters()
    ]:
        raise ValueError(
            f"the fused {kind} has only the default layer sizes; this one "
            f'differs: use sgd = "autograd"'
        )
    return heads


def _parameters(
    net: nn.Module,
) -> tuple[list[nn.Parameter], list[nn.Parameter | None], list[nn.Parameter]]:
    """The Linear weights, the Linear biases (None where absent) and the LayerNorm
    parameters, in module order."""
    linears = [m for m in net.modules() if isinstance(m, nn.Linear)]
    norms = [p for m in net.modules() if isinstance(m, nn.LayerNorm) for p in (m.weight, m.bias)]
    return [m.weight for m in linears], [m.bias for m in linears], norms


class FusedSGD:
    """SGD with momentum (torch.optim.SGD's rule) whose steps run `fit` in one compiled call.

    The network's parameters are rebound as views of one flat float32 vector (the network
    is used as before: rollouts and checkpoints read it); gradients and momentum live in
    flat vectors too. `state_dict` / `load_state_dict` carry the momentum and the lr.
    With `bf16=False` every product is float32: the same function as autograd's step.
    With `threads` > 1 each batch is split into that many parts, computed in parallel and
    their gradients summed: the result depends on `threads` (rounding), never on timing.
    """

    def __init__(
        self, net: nn.Module, lr: float, momentum: float, bf16: bool = True, threads: int = 1
    ):
        if threads < 1:
            raise ValueError(f"threads must be >= 1, got {threads}")
        self._heads = _heads(net)
        self.lr, self.momentum, self.started, self.bf16 = lr, momentum, False, bf16
        self.threads = threads
        params = list(net.parameters())
        total = sum(p.numel() for p in params)
        self.theta, self.mom = torch.zeros(total), torch.zeros(total)
        self._grads = torch.zeros(threads, total)
        self.grad = self._grads[0]  # the summed gradient of the last step
        self.theta_b = np.zeros(total, np.uint16)
        offset, start = {}, 0
        with torch.no_grad():
            for p in params:
                offset[id(p)] = start
                self.theta[start : start + p.numel()] = p.reshape(-1)
                p.data = self.theta[start : start + p.numel()].view_as(p)
                start += p.numel()
        weights, biases, norms = _parameters(net)
        self._layouts = (
            np.array([(offset[id(w)], *w.shape) for w in weights], np.int64),
            np.array(
                [(offset[id(b)], b.numel()) if b is not None else (0, 0) for b in biases], np.int64
            ),
            np.array([(offset[id(p)], p.numel()) for p in norms] or [(0, 0)], np.int64),
        )

    def fit(
        self,
        robot: torch.Tensor,
        humans: torch.Tensor,
        mask: torch.Tensor,
        target: torch.Tensor,
        batches: torch.Tensor,
        clip: float,
    ) -> np.ndarray:
        """One step per row of `batches` (indices into the memory rows); the losses."""
        numba.set_num_threads(min(self.threads, numba.config.NUMBA_NUM_THREADS))  # type: ignore[attr-defined]
        losses = _fit(
            self.theta.numpy(),
            self.theta_b,
            self._grads.numpy(),
            self.mom.numpy(),
            *self._layouts,
            robot.numpy(),
            humans.numpy(),
            mask.numpy(),
            target.numpy(),
            batches.numpy().astype(np.int64),
            self.lr,
            self.momentum,
            self.started,
            clip,
            self.bf16,
            self._heads,
        )
        self.started = self.started or len(batches) > 0
        return losses

    def state_dict(self) -> dict[str, Any]:
        """Momentum, lr and whether a step was taken (the first step sets momentum = grad)."""
        return {
            "fused": True,
            "lr": self.lr,
            "momentum": self.momentum,
            "started": self.started,
            "buffer": self.mom.clone(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore from `state_dict`."""
        if not state.get("fused"):
            raise ValueError("this checkpoint's optimizer state is not a fused SGD's")
        self.lr, self.momentum, self.started = state["lr"], state["momentum"], state["started"]
        self.mom.copy_(state["buffer"])


class FusedValue:
    """V(robot, humans, mask) of a SARL or NavFormer in one compiled float32 call: the
    network's own forward without PyTorch's per-operation overhead (a decision's values in
    a fraction of the traced network's time). It reads the parameters in place, so it follows
    training; `supports(net)` says whether a network has one."""

    def __init__(self, net: nn.Module):
        self._heads = _heads(net)
        self.net = net
        self._key: tuple[int, ...] = ()

    @staticmethod
    def supports(net: nn.Module) -> bool:
        """Whether `net` has a fused forward here."""
        try:
            _heads(net)
        except (RuntimeError, ValueError):
            return False
        return True

    def __call__(self, robot: np.ndarray, humans: np.ndarray, mask: np.ndarray) -> np.ndarray:
        """V (B,) of float32 robot (B, R), humans (B, N, 7), mask (B, N)."""
        key = tuple(p.data_ptr() for p in self.net.parameters())
        if key != self._key:  # parameters rebound (a new FusedSGD, load_state_dict is in place)
            weights, biases, norms = _parameters(self.net)
            empty = np.zeros(0, np.float32)
            self._args = (
                List([w.detach().numpy() for w in weights]),
                List([np.zeros((0, 0), np.uint16) for _ in weights]),
                List([b.detach().numpy() if b is not None else empty for b in biases]),
                List([p.detach().numpy() for p in norms] or [empty]),
            )
            self._key = key
        return _values(*self._args, robot, humans, mask, self._heads)
