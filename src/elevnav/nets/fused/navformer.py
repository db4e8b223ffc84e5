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
