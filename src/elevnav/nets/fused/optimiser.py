"""The compiled entry points (a batch of SGD steps, a batch of values) and their Python
faces: `FusedSGD` and `FusedValue`."""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
import torch
from numba import prange
from numba.typed import List
from torch import nn

from elevnav.nets.common import ROBOT_IN
from elevnav.nets.fused.blas import _JIT, _MKL, _mkl_threads_local, _to_bf16
from elevnav.nets.fused.navformer import _navformer_backward, _navformer_forward
from elevnav.nets.fused.primitives import _clip_and_step, _gather, _squared_error
from elevnav.nets.fused.sarl import _sarl_backward, _sarl_forward

FUSED_NETWORKS = ("SARL", "NavFormer")
"""The network classes with a fused pass."""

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
    ws_bf: Any,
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
        f = _sarl_forward(ws, ws_bf, bs, rob, hum, scene, first, low)
        sq, dv = _squared_error(f.head[3], tgt, total)
        _sarl_backward(ws, ws_bf, dws, dbs, rob, hum, scene, first, low, f, dv)
    else:
        g = _navformer_forward(ws, ws_bf, bs, norms, rob, hum, scene, first, heads, low)
        sq, dv = _squared_error(g.head[3], tgt, total)
        _navformer_backward(
            ws, ws_bf, dws, dbs, norms, dnorms, rob, hum, scene, first, heads, low, g, dv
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
    ws_bf: Any,
    bs: Any,
    norms: Any,
    robot: np.ndarray,
    humans: np.ndarray,
    mask: np.ndarray,
    heads: int,
) -> np.ndarray:
    """V (B,) of SARL (heads = 0) or NavFormer in float32, MKL on the calling thread alone:
    a decision's products are too small to share, and a second MKL thread only spins (two
    evaluations at once on two cores took 3x as long; README, decision time)."""
    before = _mkl_threads_local(1)
    rob, hum, scene, first, _ = _gather(
        robot, humans, mask, np.zeros((robot.shape[0], 1)), np.arange(robot.shape[0])
    )
    if heads == 0:
        head = _sarl_forward(ws, ws_bf, bs, rob, hum, scene, first, False).head
    else:
        head = _navformer_forward(ws, ws_bf, bs, norms, rob, hum, scene, first, heads, False).head
    _mkl_threads_local(before)
    return head[3][:, 0]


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
    robot_in = getattr(net, "robot_in", ROBOT_IN)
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
