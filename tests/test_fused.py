"""The fused SGD step against PyTorch's autograd and torch.optim.SGD."""

import numpy as np
import pytest
import torch

from elevnav.nets import SARL, NavFormer, make_network
from elevnav.nets.fused import FusedSGD, FusedValue, _exp_nonpositive
from elevnav.train.trainer import ReplayMemory, fit_batches

# A network name, and ":9" for a unicycle robot's 9 robot features.
networks = pytest.mark.parametrize("name", ["sarl", "navformer", "sarl:9", "navformer:9"])


def _robot_in(name: str) -> int:
    return int(name.partition(":")[2] or 7)


def _memory(name: str, rows: int = 300) -> ReplayMemory:
    """Random rows for network `name` (see `networks`)."""
    robot_in = _robot_in(name)
    rng = np.random.default_rng(0)
    mask = (rng.random((rows, 8)) < 0.7).astype(np.float32)
    mask[0] = 0.0  # a scene without humans
    mask[1] = 1.0
    memory = ReplayMemory(rows, 8, robot_in)
    memory.push(
        rng.normal(size=(rows, robot_in)),
        rng.normal(size=(rows, 8, 7)) * mask[..., None],
        mask,
        rng.normal(size=rows),
    )
    return memory


def _twins(name: str) -> tuple[torch.nn.Module, torch.nn.Module]:
    torch.manual_seed(0)
    kwargs = {"robot_in": _robot_in(name)}
    net = name.partition(":")[0]
    a, b = make_network(net, **kwargs), make_network(net, **kwargs)
    b.load_state_dict(a.state_dict())
    return a, b


def _autograd_grads(net: torch.nn.Module, memory: ReplayMemory, idx: torch.Tensor):
    value, _ = net(memory.robot[idx], memory.humans[idx], memory.mask[idx])
    loss = torch.nn.functional.mse_loss(value, memory.target[idx])
    net.zero_grad()
    loss.backward()
    return float(loss.detach()), torch.cat([p.grad.reshape(-1) for p in net.parameters()])


@networks
def test_float32_gradient_equals_autograd(name):
    memory = _memory(name)
    fused_net, ref = _twins(name)
    idx = torch.arange(100)
    loss, grad = _autograd_grads(ref, memory, idx)
    opt = FusedSGD(fused_net, lr=0.0, momentum=0.9, bf16=False)
    losses = opt.fit(memory.robot, memory.humans, memory.mask, memory.target, idx[None], 0.0)
    assert losses[0] == pytest.approx(loss, rel=1e-5)
    torch.testing.assert_close(opt.grad, grad, rtol=1e-4, atol=1e-6)


@networks
def test_a_batch_split_over_threads_has_the_same_gradient(name):
    memory = _memory(name)
    a, b = _twins(name)
    idx = torch.arange(100)[None]
    whole = FusedSGD(a, lr=0.0, momentum=0.9, bf16=False)
    split = FusedSGD(b, lr=0.0, momentum=0.9, bf16=False, threads=2)
    loss = whole.fit(memory.robot, memory.humans, memory.mask, memory.target, idx, 0.0)
    assert split.fit(memory.robot, memory.humans, memory.mask, memory.target, idx, 0.0)[
        0
    ] == pytest.approx(loss[0], rel=1e-6)
    torch.testing.assert_close(split.grad, whole.grad, rtol=1e-5, atol=1e-7)


@networks
def test_float32_steps_equal_torch_sgd_with_clipping(name):
    memory = _memory(name)
    fused_net, ref = _twins(name)
    batches = torch.randint(300, (5, 100), generator=torch.Generator().manual_seed(1))
    ref_opt = torch.optim.SGD(ref.parameters(), lr=0.01, momentum=0.9)
    ref_loss = fit_batches(ref, ref_opt, memory, batches, grad_clip=0.5)
    opt = FusedSGD(fused_net, lr=0.01, momentum=0.9, bf16=False)
    loss = fit_batches(fused_net, opt, memory, batches, grad_clip=0.5)
    assert loss == pytest.approx(ref_loss, rel=1e-4)
    # atol: a few biases have a gradient of exactly zero in theory (a shift that no softmax
    # sees), so both sides step by rounding noise of ~1e-7 there.
    for p, q in zip(fused_net.parameters(), ref.parameters()):
        torch.testing.assert_close(p, q, rtol=1e-4, atol=1e-4)


@networks
def test_bfloat16_step_is_close(name):
    memory = _memory(name)
    fused_net, ref = _twins(name)
    idx = torch.arange(100, 200)
    loss, grad = _autograd_grads(ref, memory, idx)
    opt = FusedSGD(fused_net, lr=0.0, momentum=0.9)
    losses = opt.fit(memory.robot, memory.humans, memory.mask, memory.target, idx[None], 0.0)
    assert losses[0] == pytest.approx(loss, rel=1e-3)
    cosine = float(opt.grad @ grad / (opt.grad.norm() * grad.norm()))
    assert cosine > 0.99


@networks
def test_state_dict_round_trip_continues_identically(name):
    memory = _memory(name)
    a, b = _twins(name)
    batches = torch.randint(300, (6, 100), generator=torch.Generator().manual_seed(2))
    opt_a = FusedSGD(a, lr=0.01, momentum=0.9)
    fit_batches(a, opt_a, memory, batches[:3])
    opt_b = FusedSGD(b, lr=0.5, momentum=0.0)
    b.load_state_dict(a.state_dict())
    opt_b.load_state_dict(opt_a.state_dict())
    fit_batches(a, opt_a, memory, batches[3:])
    fit_batches(b, opt_b, memory, batches[3:])
    for p, q in zip(a.parameters(), b.parameters()):
        assert torch.equal(p, q)


@networks
def test_fused_values_follow_the_network_through_training(name):
    memory = _memory(name)
    net, _ = _twins(name)
    values = FusedValue(net)
    robot, humans, mask = (t[:50].numpy() for t in (memory.robot, memory.humans, memory.mask))

    def reference() -> np.ndarray:
        with torch.no_grad():
            return net(*(torch.from_numpy(a) for a in (robot, humans, mask)))[0][:, 0].numpy()

    np.testing.assert_allclose(values(robot, humans, mask), reference(), rtol=1e-5, atol=1e-6)
    before = values(robot, humans, mask)
    opt = FusedSGD(net, lr=0.01, momentum=0.9)  # rebinds the parameters
    fit_batches(net, opt, memory, torch.arange(200).view(2, 100))
    after = values(robot, humans, mask)
    assert not np.allclose(after, before)
    np.testing.assert_allclose(after, reference(), rtol=1e-5, atol=1e-6)


def test_vectorised_exp_matches_numpy():
    x = np.concatenate([np.linspace(-87.0, 0.0, 100001), [-1e-30, -0.0]]).astype(np.float32)
    y = x.copy()
    _exp_nonpositive(y)
    np.testing.assert_allclose(y, np.exp(x.astype(np.float64)), rtol=4e-7, atol=0)


@pytest.mark.parametrize(
    "net",
    [
        lambda: SARL(mlp1=(150, 120, 100)),
        lambda: SARL(mlp3=(150, 100)),
        lambda: NavFormer(embed=(150, 100, 64)),
    ],
    ids=["sarl-mlp1", "sarl-mlp3", "navformer-embed"],
)
def test_other_sizes_fall_back_to_the_module(net):
    from elevnav.policies import ValuePolicy

    net = net().eval()
    assert not FusedValue.supports(net)
    with pytest.raises(ValueError, match="default layer sizes"):
        FusedSGD(net, 0.01, 0.9)
    rng = np.random.default_rng(0)
    robot = rng.normal(size=(6, 7)).astype(np.float32)
    humans = rng.normal(size=(6, 5, 7)).astype(np.float32)
    mask = np.ones((6, 5), np.float32)
    policy = ValuePolicy(net, 17, 0.97)
    with torch.no_grad():
        want = net(torch.from_numpy(robot), torch.from_numpy(humans), torch.from_numpy(mask))[0]
        got = policy._value(robot, humans, mask)
    np.testing.assert_allclose(got, want.numpy()[:, 0], rtol=1e-6, atol=1e-6)
