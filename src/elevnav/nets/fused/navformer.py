"""NavFormer's fused forward and backward passes: layer norm, attention, channel pooling."""

from __future__ import annotations

from collections import namedtuple
from typing import Any

import numba
import numpy as np

from elevnav.nets.fused.blas import _JIT, _exp_nonpositive, _to_bf16
from elevnav.nets.fused.primitives import (
    _dense,
    _dense_back,
    _dense_relu,
    _head,
    _head_back,
    _pair,
    _relu_back,
)
from elevnav.nets.fused.sarl import _embed, _embed_back

# ----------------------------------------------------------------------------------------------
# NavFormer's layer table (as SARL's, `_bf` names the bfloat16 copies): layers 0-2 are the
# joint MLP it shares with SARL (`sarl.EMBED_*`); its norms are norm1 and norm2 (weight, bias).

QKV, ATTN_OUT = 3, 4
"""The encoder's attention: the query-key-value projection and the output projection."""
FF_IN, FF_OUT = 5, 6
"""The encoder's feed-forward layers."""
CHANNELS = 7
"""channel_weights: the scores of the pooling over the humans."""
NAV_HEAD = 8
"""The head, layers 8-11: the value."""

_LN_EPS = 1e-5  # nn.LayerNorm's default


@numba.njit(**_JIT)
def _layer_norm(
    x: np.ndarray,
    g: np.ndarray,
    beta: np.ndarray,
    y: np.ndarray,
    y_bf: np.ndarray,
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
    _to_bf16(y, y_bf)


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
    mixed_bf: np.ndarray,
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
    _to_bf16(mixed, mixed_bf)


@numba.njit(**_JIT)
def _attend_back(
    dmixed: np.ndarray,
    qkv: np.ndarray,
    scene: np.ndarray,
    first: np.ndarray,
    heads: int,
    attn: np.ndarray,
    dqkv: np.ndarray,
    dqkv_bf: np.ndarray,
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
    _to_bf16(dqkv, dqkv_bf)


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
    dc_bf: np.ndarray,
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
    _to_bf16(dc, dc_bf)


NavPass = namedtuple(
    "NavPass",
    "z0 z0_bf e e_bf qkv attn mix mix_bf x1 x1_bf xh1 rs1 f1 f1_bf z z_bf xh2 rs2 w x3 head",
)


@numba.njit(**_JIT)
def _navformer_forward(
    ws: Any,
    ws_bf: Any,
    bs: Any,
    norms: Any,
    rob: np.ndarray,
    hum: np.ndarray,
    scene: np.ndarray,
    first: np.ndarray,
    heads: int,
    low: bool,
) -> NavPass:
    """NavFormer (one encoder layer) on packed rows; the value is `.head[3]`."""
    nb = rob.shape[0]
    z0, z0_bf, e, e_bf = _embed(ws, ws_bf, bs, rob, hum, scene, low)
    n, d = e.shape
    qkv = np.empty((n, ws[QKV].shape[0]), np.float32)
    _dense(e, e_bf, ws[QKV], ws_bf[QKV], bs[QKV], qkv, low)
    most = 0
    for b in range(nb):
        most = max(most, first[b + 1] - first[b])
    attn = np.empty((heads, n, most), np.float32)
    mix, mix_bf = _pair(n, d)
    _attend(qkv, scene, first, heads, attn, mix, mix_bf)
    t = np.empty((n, d), np.float32)
    _dense(mix, mix_bf, ws[ATTN_OUT], ws_bf[ATTN_OUT], bs[ATTN_OUT], t, low)
    t += e
    x1, x1_bf = _pair(n, d)
    xh1, rs1 = np.empty((n, d), np.float32), np.empty(n, np.float32)
    _layer_norm(t, norms[0], norms[1], x1, x1_bf, xh1, rs1)
    f1, f1_bf = _pair(n, ws[FF_IN].shape[0])
    _dense_relu(x1, x1_bf, ws[FF_IN], ws_bf[FF_IN], bs[FF_IN], f1, f1_bf, low)
    _dense(f1, f1_bf, ws[FF_OUT], ws_bf[FF_OUT], bs[FF_OUT], t, low)
    t += x1
    z, z_bf = _pair(n, d)
    xh2, rs2 = np.empty((n, d), np.float32), np.empty(n, np.float32)
    _layer_norm(t, norms[2], norms[3], z, z_bf, xh2, rs2)
    c = np.empty((n, d), np.float32)
    _dense(z, z_bf, ws[CHANNELS], ws_bf[CHANNELS], bs[CHANNELS], c, low)
    w = np.empty((n, d), np.float32)
    crowd = np.empty((nb, d), np.float32)
    _channel_pool(c, e, first, w, crowd)
    k = rob.shape[1]
    x3 = np.empty((nb, k + d), np.float32)
    x3[:, :k] = rob
    x3[:, k:] = crowd
    return NavPass(
        z0,
        z0_bf,
        e,
        e_bf,
        qkv,
        attn,
        mix,
        mix_bf,
        x1,
        x1_bf,
        xh1,
        rs1,
        f1,
        f1_bf,
        z,
        z_bf,
        xh2,
        rs2,
        w,
        x3,
        _head(x3, ws, bs, NAV_HEAD),
    )


@numba.njit(**_JIT)
def _navformer_backward(
    ws: Any,
    ws_bf: Any,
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
    dx3 = _head_back(f.x3, ws, NAV_HEAD, f.head, dws, dbs, dv)
    n, d = f.e.shape
    de = np.empty((n, d), np.float32)
    dc, dc_bf = _pair(n, d)
    _channel_pool_back(dx3[:, dx3.shape[1] - d :], f.e, f.w, first, de, dc, dc_bf)
    dz = np.empty((n, d), np.float32)
    _dense_back(dc, dc_bf, f.z, f.z_bf, ws, ws_bf, dws, dbs, CHANNELS, dz, True, low)
    dt2, dt2_bf = _pair(n, d)
    _layer_norm_back(dz, f.xh2, f.rs2, norms[2], dnorms[2], dnorms[3], dt2)
    _to_bf16(dt2, dt2_bf)
    df1 = np.empty(f.f1.shape, np.float32)
    _dense_back(dt2, dt2_bf, f.f1, f.f1_bf, ws, ws_bf, dws, dbs, FF_OUT, df1, True, low)
    dg1, dg1_bf = _pair(n, df1.shape[1])
    _relu_back(df1, f.f1, dg1, dg1_bf)
    dx1 = np.empty((n, d), np.float32)
    _dense_back(dg1, dg1_bf, f.x1, f.x1_bf, ws, ws_bf, dws, dbs, FF_IN, dx1, True, low)
    dx1 += dt2
    dt1, dt1_bf = _pair(n, d)
    _layer_norm_back(dx1, f.xh1, f.rs1, norms[0], dnorms[0], dnorms[1], dt1)
    _to_bf16(dt1, dt1_bf)
    dmix = np.empty((n, d), np.float32)
    _dense_back(dt1, dt1_bf, f.mix, f.mix_bf, ws, ws_bf, dws, dbs, ATTN_OUT, dmix, True, low)
    de += dt1
    dqkv, dqkv_bf = _pair(n, f.qkv.shape[1])
    _attend_back(dmix, f.qkv, scene, first, heads, f.attn, dqkv, dqkv_bf)
    de2 = np.empty((n, d), np.float32)
    _dense_back(dqkv, dqkv_bf, f.e, f.e_bf, ws, ws_bf, dws, dbs, QKV, de2, True, low)
    de += de2
    _embed_back(ws, ws_bf, dws, dbs, rob, hum, scene, low, f.z0, f.z0_bf, f.e, de)
