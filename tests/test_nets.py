"""Value networks: masking, permutation invariance, and the return contract."""

from __future__ import annotations

import pytest
import torch

from elevnav.nets import NETWORKS, make_network


@pytest.fixture(params=sorted(NETWORKS))
def net(request):
    torch.manual_seed(0)
    return make_network(request.param).eval()


def _inputs(b=4, n=6, present=4):
    g = torch.Generator().manual_seed(1)
    robot = torch.randn(b, 7, generator=g)
    humans = torch.randn(b, n, 7, generator=g)
    mask = torch.zeros(b, n)
    mask[:, :present] = 1
    return robot, humans, mask


def test_output_shapes(net):
    robot, humans, mask = _inputs()
    value, weights = net(robot, humans, mask)
    assert value.shape == (4, 1) and weights.shape == (4, 6)
    assert torch.all(weights[:, 4:] == 0)
    torch.testing.assert_close(weights.sum(1), torch.ones(4))


def test_padding_and_absent_humans_do_not_matter(net):
    robot, humans, mask = _inputs()
    value, _ = net(robot, humans, mask)
    garbage = humans.clone()
    garbage[:, 4:] = 1e3
    torch.testing.assert_close(net(robot, garbage, mask)[0], value)
    more = torch.cat([humans, torch.randn(4, 3, 7)], 1)
    torch.testing.assert_close(
        net(robot, more, torch.cat([mask, torch.zeros(4, 3)], 1))[0], value, rtol=1e-5, atol=1e-5
    )
    torch.testing.assert_close(
        net(robot, humans[:, :4], mask[:, :4])[0], value, rtol=1e-5, atol=1e-5
    )


def test_permutation_invariance(net):
    robot, humans, mask = _inputs(present=6)
    perm = torch.tensor([3, 0, 5, 1, 4, 2])
    v1, w1 = net(robot, humans, mask)
    v2, w2 = net(robot, humans[:, perm], mask[:, perm])
    torch.testing.assert_close(v1, v2, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(w1[:, perm], w2, rtol=1e-5, atol=1e-5)


def test_empty_crowd_is_finite(net):
    robot, humans, mask = _inputs(present=0)
    value, weights = net(robot, humans, mask)
    assert torch.isfinite(value).all() and torch.all(weights == 0)


def test_nothing_stored_on_the_module(net):
    before = set(vars(net))
    net(*_inputs())
    assert set(vars(net)) == before


def test_traceable(net):
    traced = torch.jit.trace(net, _inputs(), check_trace=False)
    torch.testing.assert_close(traced(*_inputs())[0], net(*_inputs())[0])


def test_unknown_network():
    with pytest.raises(ValueError, match="unknown network 'cadrl2'"):
        make_network("cadrl2")
