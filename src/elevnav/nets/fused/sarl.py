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
# SARL's layer table: its Linear modules in `named_parameters` order (`optimiser._heads` checks
# the shapes against the default network's). A name ending in `_bf` is the bfloat16 copy of
# the array it names (empty when the pass runs in float32).

EMBED_ROBOT, EMBED_HUMAN, EMBED_OUT = 0, 1, 2
"""mlp1 (both networks open with it): its first layer's robot and human halves, then the rest."""
MLP2_IN, MLP2_OUT = 3, 4
ATTN_HUMAN, ATTN_MEAN, ATTN_HIDDEN, ATTN_SCORE = 5, 6, 7, 8
"""The attention MLP: its first layer's per-human and crowd-mean halves, then two more."""
SARL_HEAD = 9
"""mlp3, layers 9-12: the value."""

SarlPass = namedtuple(
    "SarlPass", "z0 z0_bf e e_bf h1 h1_bf hf q q_bf q2 q2_bf p inv mean mean_bf x3 head"
)


@numba.njit(**_JIT)
def _split_dense_relu(
    xs: np.ndarray,
    xs_bf: np.ndarray,
    ks: int,
    xr: np.ndarray,
    xr_bf: np.ndarray,
    kr: int,
    scene: np.ndarray,
    ws: Any,
    ws_bf: Any,
    bs: Any,
    low: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """relu(W [row, its scene's vector] + b) per row, the layer written as its two halves:
    dense layer kr on the rows xr, dense layer ks once per scene on xs, added; the result
    and its bfloat16 copy."""
    ys = np.empty((xs.shape[0], ws[ks].shape[0]), np.float32)
    _dense(xs, xs_bf, ws[ks], ws_bf[ks], bs[ks], ys, low)
    z, z_bf = _pair(xr.shape[0], ws[kr].shape[0])
    _dense(xr, xr_bf, ws[kr], ws_bf[kr], bs[kr], z, low)
    _spread(ys, scene, z)
    _bias_relu(z, bs[kr][:0], z_bf)
    return z, z_bf


@numba.njit(**_JIT)
def _split_dense_relu_back(
    dz: np.ndarray,
    z: np.ndarray,
    xs: np.ndarray,
    xs_bf: np.ndarray,
    ks: int,
    xr: np.ndarray,
    xr_bf: np.ndarray,
    kr: int,
    scene: np.ndarray,
    ws: Any,
    ws_bf: Any,
    dws: Any,
    dbs: Any,
    low: bool,
    want_dx: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """Backward of `_split_dense_relu` from dz (wrt its output z): accumulates both layers'
    gradients; returns (d xs, d xr), filled when `want_dx`."""
    da = np.empty(z.shape, np.float32)
    da_bf = np.empty(z.shape if low else (0, 0), np.uint16)
    _relu_back(dz, z, da, da_bf)
    dxr = np.empty(xr.shape, np.float32)
    _dense_back(da, da_bf, xr, xr_bf, ws, ws_bf, dws, dbs, kr, dxr, want_dx, low)
    das, das_bf = _pair(xs.shape[0], da.shape[1])
    _pool(da, scene, np.ones(da.shape[0], np.float32), das)
    _to_bf16(das, das_bf)
    dxs = np.empty(xs.shape, np.float32)
    _dense_back(das, das_bf, xs, xs_bf, ws, ws_bf, dws, dbs, ks, dxs, want_dx, low)
    return dxs, dxr


@numba.njit(**_JIT)
def _embed(
    ws: Any, ws_bf: Any, bs: Any, rob: np.ndarray, hum: np.ndarray, scene: np.ndarray, low: bool
) -> tuple[np.ndarray, ...]:
    """The per-human joint MLP both networks open with (layers 0-2: its first layer split
    into a robot part computed once per scene and a human part): z0, e and their copies."""
    no_bf = np.empty((0, 0), np.uint16)
    z0, z0_bf = _split_dense_relu(
        rob, no_bf, EMBED_ROBOT, hum, no_bf, EMBED_HUMAN, scene, ws, ws_bf, bs, False
    )
    e, e_bf = _pair(hum.shape[0], ws[EMBED_OUT].shape[0])
    _dense_relu(z0, z0_bf, ws[EMBED_OUT], ws_bf[EMBED_OUT], bs[EMBED_OUT], e, e_bf, low)
    return z0, z0_bf, e, e_bf


@numba.njit(**_JIT)
def _sarl_forward(
    ws: Any,
    ws_bf: Any,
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
    z0, z0_bf, e, e_bf = _embed(ws, ws_bf, bs, rob, hum, scene, low)
    h1, h1_bf = _pair(n, ws[MLP2_IN].shape[0])
    _dense_relu(e, e_bf, ws[MLP2_IN], ws_bf[MLP2_IN], bs[MLP2_IN], h1, h1_bf, low)
    hf = np.empty((n, ws[MLP2_OUT].shape[0]), np.float32)
    _dense(h1, h1_bf, ws[MLP2_OUT], ws_bf[MLP2_OUT], bs[MLP2_OUT], hf, low)
    # attention scores from [e_i, mean e] and their softmax over each scene's humans
    inv = _per_row_inverse_count(scene, first)
    mean, mean_bf = _pair(nb, e.shape[1])
    _pool(e, scene, inv, mean)
    _to_bf16(mean, mean_bf)
    q, q_bf = _split_dense_relu(
        mean, mean_bf, ATTN_MEAN, e, e_bf, ATTN_HUMAN, scene, ws, ws_bf, bs, low
    )
    q2, q2_bf = _pair(n, ws[ATTN_HIDDEN].shape[0])
    _dense_relu(q, q_bf, ws[ATTN_HIDDEN], ws_bf[ATTN_HIDDEN], bs[ATTN_HIDDEN], q2, q2_bf, low)
    s = np.empty((n, 1), np.float32)
    _dense(q2, q2_bf, ws[ATTN_SCORE], ws_bf[ATTN_SCORE], bs[ATTN_SCORE], s, False)
    p = _scene_softmax(s[:, 0], first)
    k = rob.shape[1]
    x3 = np.empty((nb, k + hf.shape[1]), np.float32)
    x3[:, :k] = rob
    crowd = np.empty((nb, hf.shape[1]), np.float32)
    _pool(hf, scene, p, crowd)
    x3[:, k:] = crowd
    return SarlPass(
        z0,
        z0_bf,
        e,
        e_bf,
        h1,
        h1_bf,
        hf,
        q,
        q_bf,
        q2,
        q2_bf,
        p,
        inv,
        mean,
        mean_bf,
        x3,
        _head(x3, ws, bs, SARL_HEAD),
    )


@numba.njit(**_JIT)
def _sarl_backward(
    ws: Any,
    ws_bf: Any,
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
    no_bf = np.empty((0, 0), np.uint16)
    dx3 = _head_back(f.x3, ws, SARL_HEAD, f.head, dws, dbs, dv)
    dh = f.hf.shape[1]
    k = rob.shape[1]
    dhf, dhf_bf = _pair(n, dh)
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
    _to_bf16(dhf, dhf_bf)
    dq2 = np.empty(f.q2.shape, np.float32)
    _dense_back(ds, no_bf, f.q2, f.q2_bf, ws, ws_bf, dws, dbs, ATTN_SCORE, dq2, True, False)
    da4, da4_bf = _pair(n, dq2.shape[1])
    _relu_back(dq2, f.q2, da4, da4_bf)
    dq = np.empty(f.q.shape, np.float32)
    _dense_back(da4, da4_bf, f.q, f.q_bf, ws, ws_bf, dws, dbs, ATTN_HIDDEN, dq, True, low)
    dmean, de = _split_dense_relu_back(
        dq,
        f.q,
        f.mean,
        f.mean_bf,
        ATTN_MEAN,
        f.e,
        f.e_bf,
        ATTN_HUMAN,
        scene,
        ws,
        ws_bf,
        dws,
        dbs,
        low,
        True,
    )
    for r in range(n):
        for j in range(de.shape[1]):
            de[r, j] += f.inv[r] * dmean[scene[r], j]
    dh1 = np.empty(f.h1.shape, np.float32)
    _dense_back(dhf, dhf_bf, f.h1, f.h1_bf, ws, ws_bf, dws, dbs, MLP2_OUT, dh1, True, low)
    da2, da2_bf = _pair(n, dh1.shape[1])
    _relu_back(dh1, f.h1, da2, da2_bf)
    de2 = np.empty(f.e.shape, np.float32)
    _dense_back(da2, da2_bf, f.e, f.e_bf, ws, ws_bf, dws, dbs, MLP2_IN, de2, True, low)
    de += de2
    _embed_back(ws, ws_bf, dws, dbs, rob, hum, scene, low, f.z0, f.z0_bf, f.e, de)


@numba.njit(**_JIT)
def _embed_back(
    ws: Any,
    ws_bf: Any,
    dws: Any,
    dbs: Any,
    rob: np.ndarray,
    hum: np.ndarray,
    scene: np.ndarray,
    low: bool,
    z0: np.ndarray,
    z0_bf: np.ndarray,
    e: np.ndarray,
    de: np.ndarray,
) -> None:
    """Backward of the per-human joint MLP (layers 0-2: robot, human, second layer) that
    both networks open with, from de (the gradient wrt its output e)."""
    no_bf = np.empty((0, 0), np.uint16)
    da1, da1_bf = _pair(e.shape[0], e.shape[1])
    _relu_back(de, e, da1, da1_bf)
    dz0 = np.empty(z0.shape, np.float32)
    _dense_back(da1, da1_bf, z0, z0_bf, ws, ws_bf, dws, dbs, EMBED_OUT, dz0, True, low)
    _split_dense_relu_back(
        dz0,
        z0,
        rob,
        no_bf,
        EMBED_ROBOT,
        hum,
        no_bf,
        EMBED_HUMAN,
        scene,
        ws,
        ws_bf,
        dws,
        dbs,
        False,
        False,
    )
