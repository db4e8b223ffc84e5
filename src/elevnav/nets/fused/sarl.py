"""SARL's fused forward and backward passes (and the per-human joint MLP both networks open
with)."""

from __future__ import annotations

from collections import namedtuple
from typing import Any

import numba
import numpy as np

from elevnav.nets.fused.blas import _JIT, _to_bf16
from elevnav.nets.fused.primitives import (
    _bias_relu,
    _dense,
    _dense_back,
    _dense_relu,
    _head,
    _head_back,
    _pair,
    _per_row_inverse_count,
    _pool,
    _relu_back,
    _scene_softmax,
    _spread,
)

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
