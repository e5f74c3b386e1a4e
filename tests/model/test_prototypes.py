"""Anchored room prototypes, WiSE-FT's interpolation and the Tip-Adapter cache: the math on small tensors."""
import math

import pytest
import torch
import torch.nn.functional as F

from cg.model.cache import cache_logits
from cg.model.prototypes import _gradients, _logits, fit_table, norm_adam, span_basis

R, D = 4, 12


def problem(n: int = 20, seed: int = 0):
    """Rows near their room's direction, but the room text embeddings point elsewhere (zero-shot is poor)."""
    g = torch.Generator().manual_seed(seed)
    centres = F.normalize(torch.randn(R, D, generator=g), dim=1)
    room = torch.arange(n) % R
    x = F.normalize(centres[room] + 0.3 * torch.randn(n, D, generator=g), dim=1)
    rooms = F.normalize(centres + 1.2 * torch.randn(R, D, generator=g), dim=1)
    return x, torch.eye(R)[room], rooms, room


def accuracy(logits, room):
    return (logits.argmax(dim=-1) == room).float().mean().item()


def test_span_basis_is_orthonormal_and_spans_the_rows():
    x = torch.randn(5, D, generator=torch.Generator().manual_seed(1))
    basis = span_basis(x)
    assert basis.shape == (D, 5)
    assert torch.allclose(basis.T @ basis, torch.eye(5), atol=1e-5)
    assert torch.allclose(x @ basis @ basis.T, x, atol=1e-5)


def test_no_step_is_zero_shot_and_training_learns_the_rooms():
    x, y, rooms, room = problem()
    ones = torch.ones(1, len(x))
    untrained = fit_table(x, y, rooms, ones, torch.tensor([0.1]), torch.tensor([0.0]), steps=0, lr=0.1)
    assert torch.allclose(untrained.logits(x)[0], x @ rooms.T / 0.1, atol=1e-5)
    trained = fit_table(x, y, rooms, ones, torch.tensor([0.1]), torch.tensor([0.0]), steps=200, lr=0.1)
    assert accuracy(untrained.logits(x)[0], room) < 0.8
    assert accuracy(trained.logits(x)[0], room) == 1.0


def test_a_strong_pull_keeps_the_table_at_the_room_embeddings():
    x, y, rooms, _ = problem()
    pulls = torch.tensor([0.0, 100.0])
    table = fit_table(x, y, rooms, torch.ones(2, len(x)), torch.tensor([0.1, 0.1]), pulls, steps=200, lr=0.05)
    moved = table.delta.flatten(1).norm(dim=1)
    assert moved[1] < 0.05 * moved[0]


def test_batched_problems_equal_each_problem_alone_and_ignore_rows_of_weight_zero():
    x, y, rooms, _ = problem()
    weights = torch.ones(3, len(x))
    weights[1, :7] = 0
    weights[2, 5:] = 0
    temperature, pull = torch.tensor([0.1, 0.05, 0.2]), torch.tensor([0.0, 0.01, 0.1])
    together = fit_table(x, y, rooms, weights, temperature, pull, steps=50, lr=0.05).logits(x)
    for p in range(3):
        rows = weights[p] > 0
        alone = fit_table(x[rows], y[rows], rooms, torch.ones(1, int(rows.sum())), temperature[p:p + 1],
                          pull[p:p + 1], steps=50, lr=0.05).logits(x)[0]
        assert torch.allclose(together[p], alone, atol=1e-3), p
    # rows a problem does not fit (weight 0) can change without changing its fit
    y_changed = y.clone()
    y_changed[:7] = y_changed[:7].roll(1, dims=1)
    changed = fit_table(x, y_changed, rooms, weights, temperature, pull, steps=50, lr=0.05).logits(x)
    assert torch.allclose(changed[1], together[1], atol=1e-5)
    assert not torch.allclose(changed[0], together[0], atol=1e-3)  # a problem that fits them does change


def test_the_low_rank_fit_is_the_fit_of_the_full_table():
    x, y, rooms, _ = problem()
    temperature, pull, steps, lr = torch.tensor([0.1]), torch.tensor([0.01]), 40, 0.05
    low_rank = fit_table(x, y, rooms, torch.ones(1, len(x)), temperature, pull, steps, lr).logits(x)[0]
    table = rooms.clone()[None].requires_grad_(True)  # the reference: the (1, R, d) table itself
    state = [(torch.zeros_like(table), torch.zeros(1))]
    for step in range(1, steps + 1):
        logits = x @ table[0].T / temperature
        loss = F.cross_entropy(logits, y.argmax(dim=1)) + pull * (table - rooms).pow(2).sum()
        (grad,) = torch.autograd.grad(loss.sum(), [table])
        with torch.no_grad():
            norm_adam([table], [grad], state, step, lr)
    assert torch.allclose(low_rank, (x @ table[0].T / temperature).detach(), atol=1e-3)


def test_norm_adam_is_adam_with_one_second_moment_per_problem():
    g = torch.Generator().manual_seed(4)
    grads = [torch.randn(2, 3, 5, generator=g, dtype=torch.float64) for _ in range(3)]
    start = torch.randn(2, 3, 5, generator=g, dtype=torch.float64)
    fresh = lambda: [(torch.zeros_like(start), torch.zeros(2, dtype=torch.float64))]
    param, state, lr, (b1, b2) = start.clone(), fresh(), 0.1, (0.9, 0.999)
    expected = start.clone()
    for p in range(2):  # the reference: problem by problem, Adam's moments written out
        m, v = torch.zeros(3, 5, dtype=torch.float64), 0.0
        for step, grad in enumerate(grads, start=1):
            m = b1 * m + (1 - b1) * grad[p]
            v = b2 * v + (1 - b2) * float(grad[p].pow(2).sum())
            expected[p] -= lr * (m / (1 - b1 ** step)) / math.sqrt(v / (1 - b2 ** step))
    for step, grad in enumerate(grads, start=1):
        norm_adam([param], [grad], state, step, lr)
    assert torch.allclose(param, expected, atol=1e-9)
    first = start.clone()
    norm_adam([first], [grads[0]], fresh(), 1, lr)  # the first step moves each problem by lr, in norm
    assert torch.allclose((first - start).flatten(1).norm(dim=1), torch.full((2,), lr, dtype=torch.float64))


def test_the_closed_form_gradients_are_autograds():
    g = torch.Generator().manual_seed(5)
    problems, n, m = 2, 6, 3
    targets = torch.rand(n, R, generator=g, dtype=torch.float64)  # soft and not summing to 1: every term shows
    share = torch.rand(problems, n, generator=g, dtype=torch.float64)
    zero_shot = torch.randn(n, R, generator=g, dtype=torch.float64)
    projected = torch.randn(n, m, generator=g, dtype=torch.float64)
    delta = torch.randn(problems, R, m, generator=g, dtype=torch.float64, requires_grad=True)
    bias = torch.randn(problems, R, generator=g, dtype=torch.float64, requires_grad=True)
    temperature, pull = torch.tensor([0.1, 0.5], dtype=torch.float64), torch.tensor([0.0, 2.0], dtype=torch.float64)
    logits = _logits(zero_shot, projected, delta, bias, temperature)
    loss = -(share[:, :, None] * targets[None] * torch.log_softmax(logits, dim=2)).sum() \
        + (pull[:, None, None] * delta.pow(2)).sum()
    on_delta, on_bias = torch.autograd.grad(loss, [delta, bias])
    closed = _gradients(logits.detach(), targets, share, projected, delta.detach(), temperature, pull)
    assert torch.allclose(closed[0], on_delta) and torch.allclose(closed[1], on_bias)


def test_wise_interpolation_goes_from_zero_shot_to_the_tuned_table():
    x, y, rooms, _ = problem()
    table = fit_table(x, y, rooms, torch.ones(1, len(x)), torch.tensor([0.1]), torch.tensor([0.0]), 100, 0.1)
    ends = table.interpolated(torch.tensor([0.0])).logits(x), table.interpolated(torch.tensor([1.0])).logits(x)
    assert torch.allclose(ends[0][0], x @ rooms.T / 0.1, atol=1e-5)
    assert torch.allclose(ends[1], table.logits(x))
    halfway = table.interpolated(torch.tensor([0.5])).logits(x)
    assert torch.allclose(halfway, (ends[0] + ends[1]) / 2, atol=1e-4)


def test_cache_is_zero_shot_at_alpha_zero_and_votes_by_its_keys():
    x, y, rooms, room = problem()
    keys, values, queries = x[:10], y[:10], x[10:]  # 10 keys of 12 dims: no shape check passes by a coincidence
    weights = torch.ones(2, 10)
    logits = cache_logits(queries, keys, values, rooms, weights, torch.tensor([0.0, 50.0]), torch.tensor([5.0, 5.0]),
                          torch.tensor([0.1, 0.1]))
    assert torch.allclose(logits[0], queries @ rooms.T / 0.1, atol=1e-5)
    assert accuracy(logits[1], room[10:]) > accuracy(logits[0], room[10:])
    # a key of weight 0 casts no vote: a cache without any key is zero-shot
    empty = cache_logits(queries, keys, values, rooms, torch.zeros(1, 10), torch.tensor([50.0]), torch.tensor([5.0]),
                         torch.tensor([0.1]))
    assert torch.allclose(empty[0], logits[0])


def test_shapes_are_checked():
    x, y, rooms, _ = problem()
    with pytest.raises(ValueError, match="weights"):
        fit_table(x, y, rooms, torch.ones(1, 3), torch.tensor([0.1]), torch.tensor([0.0]), 1, 0.1)
    with pytest.raises(ValueError, match="keys"):
        cache_logits(x, x, y[:3], rooms, torch.ones(1, len(x)), *torch.ones(3, 1))
