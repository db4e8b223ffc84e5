"""The fused SGD step: forward, backward, gradient clipping and SGD with momentum of a whole
batch of the value network in one compiled call, for SARL and NavFormer.

Why: a training step is ~40 matrix products of a few MFLOP each plus ~100 small elementwise
operations; eager PyTorch pays 10-20 us of dispatch per operation and its float32 products
run at ~90 GFLOP/s here, so a step took 5-10 ms. Here the elementwise work is numba loops on
preallocated arrays, and the matrix products call MKL (the copy inside PyTorch's own library)
directly: `cblas_gemm_bf16bf16f32` (bfloat16 inputs, float32 accumulation and output, the
AMX units where the CPU has them) for the per-human layers, float32 `sgemm` for the thin ones
(7 inputs or 1 output). Weights, gradients and momentum stay float32 (mixed precision, as in
GPU training); only the matrix inputs are rounded to bfloat16.

Humans that are absent (mask 0) are dropped before the first layer: their rows contribute
nothing to the value or the gradient in the reference network, so the step is the same
function with less work. `tests/test_fused.py` checks loss and gradients against autograd.
"""

from __future__ import annotations

import ctypes
from pathlib import Path
from typing import Any

import llvmlite.binding as llvm
import numba
import numpy as np
import torch
from numba import types
from torch import nn

__all__ = ["FusedSGD", "fused_available"]

_LIB = Path(torch.__file__).parent / "lib" / "libtorch_cpu.so"
_BF16_GEMM = "cblas_gemm_bf16bf16f32"
_F32_GEMM = "sgemm_"


def _has_mkl() -> bool:
    try:
        lib = ctypes.CDLL(str(_LIB))
        getattr(lib, _BF16_GEMM), getattr(lib, _F32_GEMM)
    except (OSError, AttributeError):
        return False
    # Compiled code finds the symbols by name (so numba can cache it to disk).
    llvm.load_library_permanently(str(_LIB))
    return True


_MKL = _has_mkl()


def fused_available() -> bool:
    """Whether PyTorch's MKL exposes the two products the fused step calls."""
    return _MKL


# Pointers are passed as 64-bit integers (the same registers in the x86-64 ABI).
_i32, _f32, _ptr = types.int32, types.float32, types.int64
_gemm_bf16_c = types.ExternalFunction(_BF16_GEMM, types.void(
    _i32, _i32, _i32, _i32, _i32, _i32, _f32, _ptr, _i32, _ptr, _i32, _f32, _ptr, _i32))
_sgemm_c = types.ExternalFunction(_F32_GEMM, types.void(*[_ptr] * 13))

_ROW_MAJOR, _NO_TRANS, _TRANS = 101, 111, 112
_N, _T = 78, 84  # 'N', 'T'

# Reassociation lets LLVM vectorise the reductions; no "nnan"/"ninf", the code relies on inf.
_JIT = dict(cache=True, error_model="numpy", fastmath={"reassoc", "contract", "nsz", "arcp"})


# ----------------------------------------------------------------------------------------------
# matrix products C = op(A) op(B) + beta C, row-major

@numba.njit(**_JIT)
def _mm_bf16(ta: bool, tb: bool, a: np.ndarray, b: np.ndarray, c: np.ndarray,
             beta: float) -> None:
    m, n = c.shape
    k = a.shape[0] if ta else a.shape[1]
    _gemm_bf16_c(_ROW_MAJOR, _TRANS if ta else _NO_TRANS, _TRANS if tb else _NO_TRANS,
                 m, n, k, 1.0, a.ctypes.data, a.shape[1], b.ctypes.data, b.shape[1], beta,
                 c.ctypes.data, n)


@numba.njit(**_JIT)
def _mm_f32(ta: bool, tb: bool, a: np.ndarray, b: np.ndarray, c: np.ndarray,
            beta: float) -> None:
    # Fortran sgemm is column-major: C^T = op(B)^T op(A)^T with the operands swapped.
    m, n = c.shape
    k = a.shape[0] if ta else a.shape[1]
    ints = np.array([n, m, k, b.shape[1], a.shape[1], n], np.int32)
    flts = np.array([1.0, beta], np.float32)
    chars = np.array([_T if tb else _N, _T if ta else _N], np.uint8)
    _sgemm_c(chars[0:].ctypes.data, chars[1:].ctypes.data, ints[0:].ctypes.data,
             ints[1:].ctypes.data, ints[2:].ctypes.data, flts[0:].ctypes.data, b.ctypes.data,
             ints[3:].ctypes.data, a.ctypes.data, ints[4:].ctypes.data, flts[1:].ctypes.data,
             c.ctypes.data, ints[5:].ctypes.data)


@numba.njit(**_JIT)
def _to_bf16(src: np.ndarray, dst: np.ndarray) -> None:
    """Round float32 to bfloat16 (nearest, ties to even), as PyTorch's `.to(bfloat16)`."""
    s = src.ravel().view(np.uint32)
    d = dst.ravel()
    for i in range(s.size):
        u = s[i]
        d[i] = np.uint16((u + np.uint32(0x7FFF) + ((u >> np.uint32(16)) & np.uint32(1)))
                         >> np.uint32(16))


# ----------------------------------------------------------------------------------------------
# layers. A dense layer is (W (out, in), its bfloat16 copy, bias (out,) or empty).

@numba.njit(**_JIT)
def _dense(x: np.ndarray, xb: np.ndarray, w: np.ndarray, wb: np.ndarray, bias: np.ndarray,
           y: np.ndarray, low: bool) -> None:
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
def _dense_back(dy: np.ndarray, dyb: np.ndarray, x: np.ndarray, xb: np.ndarray,
                w: np.ndarray, wb: np.ndarray, dw: np.ndarray, dbias: np.ndarray,
                dx: np.ndarray, want_dx: bool, low: bool) -> None:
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
def _dense_relu(x: np.ndarray, xb: np.ndarray, w: np.ndarray, wb: np.ndarray,
                bias: np.ndarray, z: np.ndarray, zb: np.ndarray, low: bool) -> None:
    """z = max(x W^T + bias, 0) and its bfloat16 copy zb."""
    _dense(x, xb, w, wb, bias[:0], z, low)
    _bias_relu(z, bias, zb)


@numba.njit(**_JIT)
def _bias_relu(z: np.ndarray, bias: np.ndarray, zb: np.ndarray) -> None:
    """z = max(z + bias, 0) in place (bias may be empty) and its bfloat16 copy zb."""
    n = z.shape[1]
    zf = z.ravel()
    zu = zf.view(np.uint32)
    zbf = zb.ravel()
    for r in range(z.shape[0]):
        for j in range(n):
            i = r * n + j
            v = zf[i] + (bias[j] if bias.size else np.float32(0.0))
            zf[i] = max(v, np.float32(0.0))
            u = zu[i]
            zbf[i] = np.uint16((u + np.uint32(0x7FFF) + ((u >> np.uint32(16)) & np.uint32(1)))
                               >> np.uint32(16))


@numba.njit(**_JIT)
def _relu_back(dz: np.ndarray, z: np.ndarray, da: np.ndarray, dab: np.ndarray) -> None:
    """da = dz where z > 0 (else 0), and its bfloat16 copy."""
    for r in range(dz.shape[0]):
        for j in range(dz.shape[1]):
            da[r, j] = dz[r, j] if z[r, j] > 0 else np.float32(0.0)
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
def _rows(buf: np.ndarray, n: int, width: int) -> np.ndarray:
    """The first n rows of `width` of a flat scratch buffer, as a contiguous (n, width)."""
    return buf[: n * width].reshape(n, width)


@numba.njit(**_JIT)
def _gather(robot: np.ndarray, humans: np.ndarray, mask: np.ndarray, target: np.ndarray,
            idx: np.ndarray, rob: np.ndarray, tgt: np.ndarray, hum: np.ndarray,
            scene: np.ndarray, first: np.ndarray) -> int:
    """Copy batch rows `idx` out of the memory: robots, targets, and the present humans
    packed row after row (scene b's humans are rows first[b]:first[b + 1]). Returns the
    number of human rows."""
    r = 0
    for b in range(idx.size):
        i = idx[b]
        rob[b] = robot[i]
        tgt[b] = target[i, 0]
        first[b] = r
        for h in range(humans.shape[1]):
            if mask[i, h] != 0:
                hum[r] = humans[i, h]
                scene[r] = b
                r += 1
    first[idx.size] = r
    return r


@numba.njit(**_JIT)
def _head_and_loss(x: np.ndarray, ws: Any, wbs: Any, bs: Any, lay0: int, acts: Any,
                   actbs: Any, tgt: np.ndarray, dv: np.ndarray) -> float:
    """The final MLP (4 dense layers from index lay0; ReLU between) on x, MSE against tgt;
    fills dv = dloss/dvalue. acts[0..2] receive the hidden activations. It runs in float32:
    one row per scene makes it cheap, and in bfloat16 imitation learning (value targets up
    to 10, lr 0.01) diverged within 300 steps where float32 did not."""
    nb = x.shape[0]
    xb = np.empty(x.shape, np.uint16)
    _to_bf16(x, xb)
    inp, inpb = x, xb
    for k in range(3):
        _dense_relu(inp, inpb, ws[lay0 + k], wbs[lay0 + k], bs[lay0 + k], acts[k], actbs[k],
                    False)
        inp, inpb = acts[k], actbs[k]
    v = np.empty((nb, 1), np.float32)
    _dense(inp, inpb, ws[lay0 + 3], wbs[lay0 + 3], bs[lay0 + 3], v, False)
    loss = 0.0
    for b in range(nb):
        d = v[b, 0] - tgt[b]
        loss += d * d
        dv[b, 0] = 2.0 * d / nb
    return loss / nb


@numba.njit(**_JIT)
def _head_back(x: np.ndarray, ws: Any, wbs: Any, lay0: int, acts: Any, actbs: Any,
               dws: Any, dbs: Any, dv: np.ndarray, dx: np.ndarray) -> None:
    """Backward of `_head_and_loss`: gradients of its layers and dx."""
    xb = np.empty(x.shape, np.uint16)
    _to_bf16(x, xb)
    dz = np.empty(acts[2].shape, np.float32)
    _dense_back(dv, xb, acts[2], actbs[2], ws[lay0 + 3], wbs[lay0 + 3],
                dws[lay0 + 3], dbs[lay0 + 3], dz, True, False)
    for k in range(2, -1, -1):
        da = np.empty(acts[k].shape, np.float32)
        dab = np.empty(acts[k].shape, np.uint16)
        _relu_back(dz, acts[k], da, dab)
        inp, inpb = (acts[k - 1], actbs[k - 1]) if k > 0 else (x, xb)
        dz = np.empty(inp.shape, np.float32)
        _dense_back(da, dab, inp, inpb, ws[lay0 + k], wbs[lay0 + k], dws[lay0 + k],
                    dbs[lay0 + k], dz, True, False)
    dx[:] = dz


@numba.njit(**_JIT)
def _clip_and_step(theta: np.ndarray, grad: np.ndarray, mom: np.ndarray, lr: float,
                   momentum: float, started: bool, clip: float) -> None:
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
# SARL

@numba.njit(**_JIT)
def _sarl_fit(theta: np.ndarray, theta_b: np.ndarray, grad: np.ndarray, mom: np.ndarray,
              ws: Any, wbs: Any, bs: Any, dws: Any, dbs: Any,
              robot: np.ndarray, humans: np.ndarray, mask: np.ndarray, target: np.ndarray,
              batches: np.ndarray, lr: float, momentum: float, started: bool,
              clip: float, low: bool) -> np.ndarray:
    """One SGD step of SARL per row of `batches` (per-human products in bfloat16 when
    `low`); the losses. Layers (Linear modules in
    order): 0 mlp1.robot, 1 mlp1.human, 2 mlp1.rest, 3-4 mlp2, 5 attention_e,
    6 attention_mean, 7-8 attention, 9-12 mlp3."""
    nb, cap_h = batches.shape[1], batches.shape[1] * humans.shape[1]
    d1 = ws[0].shape[0]
    de = ws[2].shape[0]
    dh1, dh = ws[3].shape[0], ws[4].shape[0]
    da = ws[5].shape[0]
    da2 = ws[7].shape[0]
    rob = np.empty((nb, 7), np.float32)
    tgt = np.empty(nb, np.float32)
    hum_all = np.empty((cap_h, 7), np.float32)
    scene = np.empty(cap_h, np.int64)
    first = np.empty(nb + 1, np.int64)
    ar = np.empty((nb, d1), np.float32)
    z0_all, z0b_all = np.empty((cap_h, d1), np.float32), np.empty((cap_h, d1), np.uint16)
    e_all, eb_all = np.empty((cap_h, de), np.float32), np.empty((cap_h, de), np.uint16)
    h1_all, h1b_all = np.empty((cap_h, dh1), np.float32), np.empty((cap_h, dh1), np.uint16)
    hf_all = np.empty((cap_h, dh), np.float32)
    q_all, qb_all = np.empty((cap_h, da), np.float32), np.empty((cap_h, da), np.uint16)
    q2_all, q2b_all = np.empty((cap_h, da2), np.float32), np.empty((cap_h, da2), np.uint16)
    s_all = np.empty((cap_h, 1), np.float32)
    p_all = np.empty(cap_h, np.float32)
    mean = np.empty((nb, de), np.float32)
    meanb = np.empty((nb, de), np.uint16)
    am = np.empty((nb, da), np.float32)
    x3 = np.empty((nb, 7 + dh), np.float32)
    acts = (np.empty((nb, ws[9].shape[0]), np.float32),
            np.empty((nb, ws[10].shape[0]), np.float32),
            np.empty((nb, ws[11].shape[0]), np.float32))
    actbs = (np.empty((nb, ws[9].shape[0]), np.uint16),
             np.empty((nb, ws[10].shape[0]), np.uint16),
             np.empty((nb, ws[11].shape[0]), np.uint16))
    dv = np.empty((nb, 1), np.float32)
    dx3 = np.empty((nb, 7 + dh), np.float32)
    losses = np.empty(batches.shape[0], np.float64)
    nob = np.empty((1, 1), np.uint16)  # the bfloat16 argument of a float32 product
    ones = np.ones(cap_h, np.float32)
    inv_all = np.empty(cap_h, np.float32)
    crowd = np.empty((nb, dh), np.float32)
    for step in range(batches.shape[0]):
        _to_bf16(theta, theta_b)
        n = _gather(robot, humans, mask, target, batches[step], rob, tgt, hum_all, scene, first)
        hum, z0, z0b = hum_all[:n], z0_all[:n], z0b_all[:n]
        e, eb, h1, h1b = e_all[:n], eb_all[:n], h1_all[:n], h1b_all[:n]
        hf, q, qb, q2, q2b = hf_all[:n], q_all[:n], qb_all[:n], q2_all[:n], q2b_all[:n]
        s, p, inv_n = s_all[:n], p_all[:n], inv_all[:n]
        # forward: mlp1 (first layer split: robot once per scene), mlp2
        _dense(rob, nob, ws[0], wbs[0], bs[0], ar, False)
        _dense(hum, nob, ws[1], wbs[1], bs[1], z0, False)
        _spread(ar, scene, z0)
        _bias_relu(z0, bs[1], z0b)
        _dense_relu(z0, z0b, ws[2], wbs[2], bs[2], e, eb, low)
        _dense_relu(e, eb, ws[3], wbs[3], bs[3], h1, h1b, low)
        _dense(h1, h1b, ws[4], wbs[4], bs[4], hf, low)
        # attention scores from [e_i, mean e] and their softmax over each scene's humans
        for r in range(n):
            b = scene[r]
            inv_n[r] = 1.0 / (first[b + 1] - first[b])
        _pool(e, scene, inv_n, mean)
        _to_bf16(mean, meanb)
        _dense(mean, meanb, ws[6], wbs[6], bs[6], am, low)
        _dense(e, eb, ws[5], wbs[5], bs[5], q, low)
        _spread(am, scene, q)
        _bias_relu(q, bs[6], qb)
        _dense_relu(q, qb, ws[7], wbs[7], bs[7], q2, q2b, low)
        _dense(q2, q2b, ws[8], wbs[8], bs[8], s, False)
        for b in range(nb):
            lo, hi = first[b], first[b + 1]
            if hi == lo:
                continue
            top = s[lo:hi, 0].max()
            tot = np.float32(0.0)
            for r in range(lo, hi):
                p[r] = np.exp(s[r, 0] - top)
                tot += p[r]
            for r in range(lo, hi):
                p[r] /= tot
        _pool(hf, scene, p, crowd)
        x3[:, :7] = rob
        x3[:, 7:] = crowd
        losses[step] = _head_and_loss(x3, ws, wbs, bs, 9, acts, actbs, tgt, dv)
        # backward
        grad[:] = 0.0
        _head_back(x3, ws, wbs, 9, acts, actbs, dws, dbs, dv, dx3)
        dc = dx3[:, 7:]
        dhf = np.empty((n, dh), np.float32)
        ds = np.empty((n, 1), np.float32)
        for b in range(nb):
            lo, hi = first[b], first[b + 1]
            dot = np.float32(0.0)
            for r in range(lo, hi):
                acc = np.float32(0.0)
                for j in range(dh):
                    dhf[r, j] = p[r] * dc[b, j]
                    acc += hf[r, j] * dc[b, j]
                ds[r, 0] = acc
                dot += p[r] * ds[r, 0]
            for r in range(lo, hi):
                ds[r, 0] = p[r] * (ds[r, 0] - dot)
        dq2 = np.empty((n, da2), np.float32)
        _dense_back(ds, nob, q2, q2b, ws[8], wbs[8], dws[8], dbs[8], dq2,
                    True, False)
        da4, da4b = np.empty((n, da2), np.float32), np.empty((n, da2), np.uint16)
        _relu_back(dq2, q2, da4, da4b)
        dq = np.empty((n, da), np.float32)
        _dense_back(da4, da4b, q, qb, ws[7], wbs[7], dws[7], dbs[7], dq, True, low)
        da3, da3b = np.empty((n, da), np.float32), np.empty((n, da), np.uint16)
        _relu_back(dq, q, da3, da3b)
        de_ = np.empty((n, de), np.float32)
        _dense_back(da3, da3b, e, eb, ws[5], wbs[5], dws[5], dbs[5], de_, True, low)
        dam = np.empty((nb, da), np.float32)
        _pool(da3, scene, ones, dam)
        damb = np.empty((nb, da), np.uint16)
        _to_bf16(dam, damb)
        dmean = np.empty((nb, de), np.float32)
        _dense_back(dam, damb, mean, meanb, ws[6], wbs[6], dws[6], dbs[6], dmean, True, low)
        for r in range(n):
            for j in range(de):
                de_[r, j] += inv_n[r] * dmean[scene[r], j]
        dhfb = np.empty((n, dh), np.uint16)
        _to_bf16(dhf, dhfb)
        dh1_ = np.empty((n, dh1), np.float32)
        _dense_back(dhf, dhfb, h1, h1b, ws[4], wbs[4], dws[4], dbs[4], dh1_, True, low)
        da2_, da2b = np.empty((n, dh1), np.float32), np.empty((n, dh1), np.uint16)
        _relu_back(dh1_, h1, da2_, da2b)
        de2 = np.empty((n, de), np.float32)
        _dense_back(da2_, da2b, e, eb, ws[3], wbs[3], dws[3], dbs[3], de2, True, low)
        de_ += de2
        da1, da1b = np.empty((n, de), np.float32), np.empty((n, de), np.uint16)
        _relu_back(de_, e, da1, da1b)
        dz0 = np.empty((n, d1), np.float32)
        _dense_back(da1, da1b, z0, z0b, ws[2], wbs[2], dws[2], dbs[2], dz0, True, low)
        da0, da0b = np.empty((n, d1), np.float32), np.empty((n, d1), np.uint16)
        _relu_back(dz0, z0, da0, da0b)
        _dense_back(da0, da0b, hum, nob, ws[1], wbs[1], dws[1], dbs[1], dz0,
                    False, False)
        dar = np.empty((nb, d1), np.float32)
        _pool(da0, scene, ones, dar)
        _dense_back(dar, nob, rob, nob, ws[0], wbs[0], dws[0], dbs[0], dar,
                    False, False)
        _clip_and_step(theta, grad, mom, lr, momentum, started or step > 0, clip)
    return losses


# ----------------------------------------------------------------------------------------------
# NavFormer

_LN_EPS = 1e-5  # nn.LayerNorm's default


@numba.njit(**_JIT)
def _layer_norm(x: np.ndarray, g: np.ndarray, beta: np.ndarray, y: np.ndarray,
                yb: np.ndarray, xhat: np.ndarray, rstd: np.ndarray) -> None:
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
def _layer_norm_back(dy: np.ndarray, xhat: np.ndarray, rstd: np.ndarray, g: np.ndarray,
                     dg: np.ndarray, dbeta: np.ndarray, dx: np.ndarray) -> None:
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
def _attend(qkv: np.ndarray, scene: np.ndarray, first: np.ndarray, heads: int,
            attn: np.ndarray, mixed: np.ndarray, mixedb: np.ndarray) -> None:
    """Multi-head self-attention of each scene's tokens among themselves: qkv (R, 3 d) holds
    q, k, v (heads side by side); attn (heads, R, n_max) receives row r's weights over its
    scene's tokens, mixed (R, d) the attended values."""
    d = mixed.shape[1]
    dh = d // heads
    scale = np.float32(1.0 / np.sqrt(dh))
    mixed[:] = 0.0
    for r in range(qkv.shape[0]):
        lo, hi = first[scene[r]], first[scene[r] + 1]
        q = qkv[r, :d]
        out = mixed[r]
        for h in range(heads):
            qh = q[h * dh:(h + 1) * dh]
            a = attn[h, r]
            top = np.float32(-np.inf)
            for c in range(hi - lo):
                kh = qkv[lo + c, d + h * dh:d + (h + 1) * dh]
                acc = np.float32(0.0)
                for j in range(dh):
                    acc += qh[j] * kh[j]
                a[c] = acc * scale
                top = max(top, a[c])
            tot = np.float32(0.0)
            for c in range(hi - lo):
                a[c] = np.exp(a[c] - top)
                tot += a[c]
            oh = out[h * dh:(h + 1) * dh]
            for c in range(hi - lo):
                a[c] /= tot
                vh = qkv[lo + c, 2 * d + h * dh:2 * d + (h + 1) * dh]
                for j in range(dh):
                    oh[j] += a[c] * vh[j]
    _to_bf16(mixed, mixedb)


@numba.njit(**_JIT)
def _attend_back(dmixed: np.ndarray, qkv: np.ndarray, scene: np.ndarray, first: np.ndarray,
                 heads: int, attn: np.ndarray, dqkv: np.ndarray, dqkvb: np.ndarray) -> None:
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
            g = dmixed[r, h * dh:(h + 1) * dh]
            qh = qkv[r, h * dh:(h + 1) * dh]
            dqh = dqkv[r, h * dh:(h + 1) * dh]
            dot = np.float32(0.0)
            for c in range(hi - lo):
                vh = qkv[lo + c, 2 * d + h * dh:2 * d + (h + 1) * dh]
                dvh = dqkv[lo + c, 2 * d + h * dh:2 * d + (h + 1) * dh]
                acc = np.float32(0.0)
                for j in range(dh):
                    acc += g[j] * vh[j]
                    dvh[j] += a[c] * g[j]
                ds[c] = acc
                dot += a[c] * acc
            for c in range(hi - lo):
                gs = a[c] * (ds[c] - dot) * scale
                kh = qkv[lo + c, d + h * dh:d + (h + 1) * dh]
                dkh = dqkv[lo + c, d + h * dh:d + (h + 1) * dh]
                for j in range(dh):
                    dqh[j] += gs * kh[j]
                    dkh[j] += gs * qh[j]
    _to_bf16(dqkv, dqkvb)


@numba.njit(**_JIT)
def _channel_pool(c: np.ndarray, e: np.ndarray, first: np.ndarray, w: np.ndarray,
                  crowd: np.ndarray) -> None:
    """w = softmax of c over each scene's humans, channel by channel; crowd = sum w * e."""
    d = c.shape[1]
    top = np.empty(d, np.float32)
    tot = np.empty(d, np.float32)
    for b in range(crowd.shape[0]):
        lo, hi = first[b], first[b + 1]
        crowd[b] = 0.0
        if hi == lo:
            continue
        top[:] = c[lo]
        for r in range(lo + 1, hi):
            for j in range(d):
                top[j] = max(top[j], c[r, j])
        tot[:] = 0.0
        for r in range(lo, hi):
            for j in range(d):
                w[r, j] = np.exp(c[r, j] - top[j])
                tot[j] += w[r, j]
        for r in range(lo, hi):
            for j in range(d):
                w[r, j] /= tot[j]
                crowd[b, j] += w[r, j] * e[r, j]


@numba.njit(**_JIT)
def _channel_pool_back(dcrowd: np.ndarray, e: np.ndarray, w: np.ndarray, first: np.ndarray,
                       de: np.ndarray, dc: np.ndarray, dcb: np.ndarray) -> None:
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


@numba.njit(**_JIT)
def _navformer_fit(theta: np.ndarray, theta_b: np.ndarray, grad: np.ndarray, mom: np.ndarray,
                   ws: Any, wbs: Any, bs: Any, dws: Any, dbs: Any, norms: Any, dnorms: Any,
                   robot: np.ndarray, humans: np.ndarray, mask: np.ndarray,
                   target: np.ndarray, batches: np.ndarray, lr: float, momentum: float,
                   started: bool, clip: float, low: bool, heads: int) -> np.ndarray:
    """One SGD step of NavFormer (one encoder layer) per row of `batches` (per-human
    products in bfloat16 when `low`); the losses.
    Layers: 0 embed.robot, 1 embed.human, 2 embed.rest, 3 qkv, 4 out, 5-6 feed-forward,
    7 channel_weights, 8-11 head; norms: norm1 (weight, bias), norm2 (weight, bias)."""
    nb, cap_h = batches.shape[1], batches.shape[1] * humans.shape[1]
    d1, d, dff = ws[0].shape[0], ws[2].shape[0], ws[5].shape[0]

    rob = np.empty((nb, 7), np.float32)
    tgt = np.empty(nb, np.float32)
    hum_all = np.empty((cap_h, 7), np.float32)
    scene = np.empty(cap_h, np.int64)
    first = np.empty(nb + 1, np.int64)
    ar = np.empty((nb, d1), np.float32)
    z0_all, z0b_all = np.empty((cap_h, d1), np.float32), np.empty((cap_h, d1), np.uint16)
    e_all, eb_all = np.empty((cap_h, d), np.float32), np.empty((cap_h, d), np.uint16)
    qkv_all = np.empty((cap_h, 3 * d), np.float32)
    attn_all = np.empty((heads, cap_h, humans.shape[1]), np.float32)
    mix_all, mixb_all = np.empty((cap_h, d), np.float32), np.empty((cap_h, d), np.uint16)
    x1_all, x1b_all = np.empty((cap_h, d), np.float32), np.empty((cap_h, d), np.uint16)
    xh1_all, rs1_all = np.empty((cap_h, d), np.float32), np.empty(cap_h, np.float32)
    f1_all, f1b_all = np.empty((cap_h, dff), np.float32), np.empty((cap_h, dff), np.uint16)
    z_all, zb_all = np.empty((cap_h, d), np.float32), np.empty((cap_h, d), np.uint16)
    xh2_all, rs2_all = np.empty((cap_h, d), np.float32), np.empty(cap_h, np.float32)
    c_all = np.empty((cap_h, d), np.float32)
    w_all = np.empty((cap_h, d), np.float32)
    t_all = np.empty((cap_h, d), np.float32)
    wide = cap_h * max(d, dff, d1)
    p1, p1b = np.empty(wide, np.float32), np.empty(wide, np.uint16)
    p2, p2b = np.empty(wide, np.float32), np.empty(wide, np.uint16)
    de_buf = np.empty(cap_h * d, np.float32)
    dqkv_buf = np.empty(cap_h * 3 * d, np.float32)
    dqkvb_buf = np.empty(cap_h * 3 * d, np.uint16)
    x3 = np.empty((nb, 7 + d), np.float32)
    acts = (np.empty((nb, ws[8].shape[0]), np.float32),
            np.empty((nb, ws[9].shape[0]), np.float32),
            np.empty((nb, ws[10].shape[0]), np.float32))
    actbs = (np.empty((nb, ws[8].shape[0]), np.uint16),
             np.empty((nb, ws[9].shape[0]), np.uint16),
             np.empty((nb, ws[10].shape[0]), np.uint16))
    dv = np.empty((nb, 1), np.float32)
    dx3 = np.empty((nb, 7 + d), np.float32)
    dar = np.empty((nb, d1), np.float32)
    ones = np.ones(cap_h, np.float32)
    nob = np.empty((1, 1), np.uint16)
    losses = np.empty(batches.shape[0], np.float64)
    for step in range(batches.shape[0]):
        _to_bf16(theta, theta_b)
        n = _gather(robot, humans, mask, target, batches[step], rob, tgt, hum_all, scene, first)
        hum, z0, z0b, e, eb = hum_all[:n], z0_all[:n], z0b_all[:n], e_all[:n], eb_all[:n]
        qkv, attn, mix, mixb = qkv_all[:n], attn_all[:, :n], mix_all[:n], mixb_all[:n]
        x1, x1b, xh1, rs1 = x1_all[:n], x1b_all[:n], xh1_all[:n], rs1_all[:n]
        f1, f1b, z, zb = f1_all[:n], f1b_all[:n], z_all[:n], zb_all[:n]
        xh2, rs2, c, w, t = xh2_all[:n], rs2_all[:n], c_all[:n], w_all[:n], t_all[:n]
        # forward: per-human embedding (first layer split), encoder layer, channel weights
        _dense(rob, nob, ws[0], wbs[0], bs[0], ar, False)
        _dense(hum, nob, ws[1], wbs[1], bs[1], z0, False)
        _spread(ar, scene, z0)
        _bias_relu(z0, bs[1], z0b)
        _dense_relu(z0, z0b, ws[2], wbs[2], bs[2], e, eb, low)
        _dense(e, eb, ws[3], wbs[3], bs[3], qkv, low)
        _attend(qkv, scene, first, heads, attn, mix, mixb)
        _dense(mix, mixb, ws[4], wbs[4], bs[4], t, low)
        t += e
        _layer_norm(t, norms[0], norms[1], x1, x1b, xh1, rs1)
        _dense_relu(x1, x1b, ws[5], wbs[5], bs[5], f1, f1b, low)
        _dense(f1, f1b, ws[6], wbs[6], bs[6], t, low)
        t += x1
        _layer_norm(t, norms[2], norms[3], z, zb, xh2, rs2)
        _dense(z, zb, ws[7], wbs[7], bs[7], c, low)
        x3[:, :7] = rob
        _channel_pool(c, e, first, w, x3[:, 7:])
        losses[step] = _head_and_loss(x3, ws, wbs, bs, 8, acts, actbs, tgt, dv)
        # backward; t, c and the scratch p1, p2 are reused as soon as their values are dead
        grad[:] = 0.0
        _head_back(x3, ws, wbs, 8, acts, actbs, dws, dbs, dv, dx3)
        de = _rows(de_buf, n, d)
        dc, dcb = _rows(p1, n, d), _rows(p1b, n, d)
        _channel_pool_back(dx3[:, 7:], e, w, first, de, dc, dcb)
        dz = t
        _dense_back(dc, dcb, z, zb, ws[7], wbs[7], dws[7], dbs[7], dz, True, low)
        dt2, dt2b = c, _rows(p1b, n, d)
        _layer_norm_back(dz, xh2, rs2, norms[2], dnorms[2], dnorms[3], dt2)
        _to_bf16(dt2, dt2b)
        df1 = _rows(p2, n, dff)
        _dense_back(dt2, dt2b, f1, f1b, ws[6], wbs[6], dws[6], dbs[6], df1, True, low)
        dg1, dg1b = _rows(p1, n, dff), _rows(p1b, n, dff)
        _relu_back(df1, f1, dg1, dg1b)
        dx1 = t
        _dense_back(dg1, dg1b, x1, x1b, ws[5], wbs[5], dws[5], dbs[5], dx1, True, low)
        dx1 += dt2
        dt1, dt1b = c, _rows(p2b, n, d)
        _layer_norm_back(dx1, xh1, rs1, norms[0], dnorms[0], dnorms[1], dt1)
        _to_bf16(dt1, dt1b)
        dmix = t
        _dense_back(dt1, dt1b, mix, mixb, ws[4], wbs[4], dws[4], dbs[4], dmix, True, low)
        de += dt1
        dqkv, dqkvb = _rows(dqkv_buf, n, 3 * d), _rows(dqkvb_buf, n, 3 * d)
        _attend_back(dmix, qkv, scene, first, heads, attn, dqkv, dqkvb)
        de2 = t
        _dense_back(dqkv, dqkvb, e, eb, ws[3], wbs[3], dws[3], dbs[3], de2, True, low)
        de += de2
        da1, da1b = _rows(p1, n, d), _rows(p1b, n, d)
        _relu_back(de, e, da1, da1b)
        dz0 = _rows(p2, n, d1)
        _dense_back(da1, da1b, z0, z0b, ws[2], wbs[2], dws[2], dbs[2], dz0, True, low)
        da0 = _rows(p1, n, d1)
        _relu_back(dz0, z0, da0, _rows(p1b, n, d1))
        _dense_back(da0, nob, hum, nob, ws[1], wbs[1], dws[1], dbs[1], dar, False, False)
        _pool(da0, scene, ones, dar)
        _dense_back(dar, nob, rob, nob, ws[0], wbs[0], dws[0], dbs[0], dar, False, False)
        _clip_and_step(theta, grad, mom, lr, momentum, started or step > 0, clip)
    return losses


# ----------------------------------------------------------------------------------------------
# the optimizer

_FITS = {"SARL": _sarl_fit, "NavFormer": _navformer_fit}


class FusedSGD:
    """SGD with momentum (torch.optim.SGD's rule) whose steps run `fit` in one compiled call.

    The network's parameters are rebound as views of one flat float32 vector (the network
    is used as before: rollouts and checkpoints read it); gradients and momentum live in two
    more flat vectors. `state_dict` / `load_state_dict` carry the momentum and the lr.
    With `bf16=False` every product is float32: the same function as autograd's step.
    """

    def __init__(self, net: nn.Module, lr: float, momentum: float, bf16: bool = True):
        if not _MKL:
            raise RuntimeError("this PyTorch has no MKL bfloat16 product: use sgd = "
                               "\"autograd\"")
        kind = type(net).__name__
        if kind not in _FITS:
            raise ValueError(f"no fused step for {kind}; use sgd = \"autograd\"")
        self._fit = _FITS[kind]
        self.lr, self.momentum, self.started, self.bf16 = lr, momentum, False, bf16
        params = list(net.parameters())
        total = sum(p.numel() for p in params)
        self.theta = torch.zeros(total)
        self.grad = torch.zeros(total)
        self.mom = torch.zeros(total)
        self.theta_b = np.zeros(total, np.uint16)
        views: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        offset = 0
        with torch.no_grad():
            for p in params:
                k = p.numel()
                self.theta[offset:offset + k] = p.reshape(-1)
                p.data = self.theta[offset:offset + k].view_as(p)
                views[id(p)] = tuple(a.numpy()[offset:offset + k] for a in  # type: ignore
                                     (self.theta, self.grad)) + (self.theta_b[offset:offset + k],)
                offset += k
        empty = np.zeros(0, np.float32)
        ws, wbs, bs, dws, dbs = [], [], [], [], []
        for m in net.modules():
            if isinstance(m, nn.Linear):
                w, dw, wb = views[id(m.weight)]
                ws.append(w.reshape(m.weight.shape))
                dws.append(dw.reshape(m.weight.shape))
                wbs.append(wb.reshape(m.weight.shape))
                b = views[id(m.bias)] if m.bias is not None else (empty, empty.copy(), None)
                bs.append(b[0])
                dbs.append(b[1])
        norms, dnorms = [], []
        for m in net.modules():
            if isinstance(m, nn.LayerNorm):
                for p in (m.weight, m.bias):
                    norms.append(views[id(p)][0])
                    dnorms.append(views[id(p)][1])
        self._layers = (tuple(ws), tuple(wbs), tuple(bs), tuple(dws), tuple(dbs))
        self._extra: tuple[Any, ...] = ()
        if kind == "NavFormer":
            if len(net.encoder) != 1:
                raise ValueError("the fused NavFormer step has one encoder layer; use sgd = "
                                 "\"autograd\" for more")
            self._layers += (tuple(norms), tuple(dnorms))
            self._extra = (net.encoder[0].heads,)

    def fit(self, robot: torch.Tensor, humans: torch.Tensor, mask: torch.Tensor,
            target: torch.Tensor, batches: torch.Tensor, clip: float) -> np.ndarray:
        """One step per row of `batches` (indices into the memory rows); the losses."""
        losses = self._fit(self.theta.numpy(), self.theta_b, self.grad.numpy(),
                           self.mom.numpy(), *self._layers, robot.numpy(), humans.numpy(),
                           mask.numpy(), target.numpy(), batches.numpy().astype(np.int64),
                           self.lr, self.momentum, self.started, clip, self.bf16,
                           *self._extra)
        self.started = self.started or len(batches) > 0
        return losses

    def state_dict(self) -> dict[str, Any]:
        """Momentum, lr and whether a step was taken (the first step sets momentum = grad)."""
        return {"fused": True, "lr": self.lr, "momentum": self.momentum,
                "started": self.started, "buffer": self.mom.clone()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore from `state_dict`."""
        if not state.get("fused"):
            raise ValueError("this checkpoint's optimizer state is not a fused SGD's")
        self.lr, self.momentum, self.started = state["lr"], state["momentum"], state["started"]
        self.mom.copy_(state["buffer"])
