"""The fused passes' building blocks on packed rows: dense layers and their backward passes,
ReLU, pooling over each scene's humans, the value head, the loss, softmax and the SGD step."""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from elevnav.nets.fused.blas import _JIT, _bf16_bits, _exp_nonpositive, _mm_bf16, _mm_f32, _to_bf16

# ----------------------------------------------------------------------------------------------
# layers. A dense layer is (W (out, in), its bfloat16 copy, bias (out,) or empty).


@numba.njit(**_JIT)
def _dense(
    x: np.ndarray,
    x_bf: np.ndarray,
    w: np.ndarray,
    w_bf: np.ndarray,
    bias: np.ndarray,
    y: np.ndarray,
    low: bool,
) -> None:
    """y = x W^T + bias; in bfloat16 (x's copy x_bf must be current) when `low`."""
    if low:
        _mm_bf16(False, True, x_bf, w_bf, y, 0.0)
    else:
        _mm_f32(False, True, x, w, y, 0.0)
    if bias.size:
        for r in range(y.shape[0]):
            for j in range(y.shape[1]):
                y[r, j] += bias[j]


@numba.njit(**_JIT)
def _dense_back(
    dy: np.ndarray,
    dy_bf: np.ndarray,
    x: np.ndarray,
    x_bf: np.ndarray,
    ws: Any,
    ws_bf: Any,
    dws: Any,
    dbs: Any,
    k: int,
    dx: np.ndarray,
    want_dx: bool,
    low: bool,
) -> None:
    """Backward of dense layer k of the tables (weights, their bfloat16 copies, and the
    gradient tables): accumulate dW += dy^T x and dbias += sum dy; dx = dy W when `want_dx`.
    With `low`, dy_bf must hold dy in bfloat16."""
    w, w_bf, dw, dbias = ws[k], ws_bf[k], dws[k], dbs[k]
    if low:
        _mm_bf16(True, False, dy_bf, x_bf, dw, 1.0)
        if want_dx:
            _mm_bf16(False, False, dy_bf, w_bf, dx, 0.0)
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
    x_bf: np.ndarray,
    w: np.ndarray,
    w_bf: np.ndarray,
    bias: np.ndarray,
    z: np.ndarray,
    z_bf: np.ndarray,
    low: bool,
) -> None:
    """z = max(x W^T + bias, 0) and its bfloat16 copy z_bf."""
    _dense(x, x_bf, w, w_bf, bias[:0], z, low)
    _bias_relu(z, bias, z_bf)


@numba.njit(**_JIT)
def _bias_relu(z: np.ndarray, bias: np.ndarray, z_bf: np.ndarray) -> None:
    """z = max(z + bias, 0) in place (bias may be empty) and its bfloat16 copy z_bf (unless z_bf
    is empty)."""
    n = z.shape[1]
    copy = z_bf.size > 0
    zf = z.ravel()
    zu = zf.view(np.uint32)
    zbf = z_bf.ravel()
    for r in range(z.shape[0]):
        for j in range(n):
            i = r * n + j
            v = zf[i] + (bias[j] if bias.size else np.float32(0.0))
            zf[i] = max(v, np.float32(0.0))
            if copy:
                zbf[i] = _bf16_bits(zu[i])


@numba.njit(**_JIT)
def _relu_back(dz: np.ndarray, z: np.ndarray, da: np.ndarray, da_bf: np.ndarray) -> None:
    """da = dz where z > 0 (else 0), and its bfloat16 copy (unless da_bf is empty)."""
    for r in range(dz.shape[0]):
        for j in range(dz.shape[1]):
            da[r, j] = dz[r, j] if z[r, j] > 0 else np.float32(0.0)
    if da_bf.size:
        _to_bf16(da, da_bf)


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
    no_bf = np.empty((0, 0), np.uint16)
    a1 = np.empty((x.shape[0], ws[lay0].shape[0]), np.float32)
    _dense_relu(x, no_bf, ws[lay0], ws[lay0], bs[lay0], a1, no_bf, False)
    a2 = np.empty((x.shape[0], ws[lay0 + 1].shape[0]), np.float32)
    _dense_relu(a1, no_bf, ws[lay0 + 1], ws[lay0 + 1], bs[lay0 + 1], a2, no_bf, False)
    a3 = np.empty((x.shape[0], ws[lay0 + 2].shape[0]), np.float32)
    _dense_relu(a2, no_bf, ws[lay0 + 2], ws[lay0 + 2], bs[lay0 + 2], a3, no_bf, False)
    v = np.empty((x.shape[0], 1), np.float32)
    _dense(a3, no_bf, ws[lay0 + 3], ws[lay0 + 3], bs[lay0 + 3], v, False)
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
    no_bf = np.empty((0, 0), np.uint16)
    dz = dv
    for k in range(3, -1, -1):
        inp = acts[k - 1] if k > 0 else x
        dx = np.empty(inp.shape, np.float32)
        _dense_back(dz, no_bf, inp, no_bf, ws, ws, dws, dbs, lay0 + k, dx, True, False)
        if k > 0:
            dz = np.empty(inp.shape, np.float32)
            _relu_back(dx, inp, dz, no_bf)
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
