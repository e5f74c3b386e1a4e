"""Sampler invariants, determinism and construction errors."""
from __future__ import annotations

import pytest
import torch

from cg.sampling import Batch, HardNegativeSampler, ObjectAnchorSampler, RoomAnchorSampler, distinct_below, random_subset

# 20 training nodes (even ids 0..38; odd ids are non-training nodes) over rooms 0..2; room 3 has none
TRAIN_NODES = torch.arange(0, 40, 2)
TRAIN_ROOM = torch.tensor([0] * 8 + [1] * 7 + [2] * 5)[torch.randperm(20, generator=torch.Generator().manual_seed(3))]
ROOM_NODES = torch.tensor([40, 41, 42, 43])
POS_WEIGHT = torch.linspace(0.1, 0.9, 20)
ROOM_OF = {int(n): int(r) for n, r in zip(TRAIN_NODES, TRAIN_ROOM)}
WEIGHT_OF = {int(n): float(w) for n, w in zip(TRAIN_NODES, POS_WEIGHT)}


def _make(cls: type, **kwargs):
    return cls(ROOM_NODES, TRAIN_NODES, TRAIN_ROOM, POS_WEIGHT, **kwargs)


def _gen(seed: int = 0) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


def _embeddings() -> torch.Tensor:
    return torch.randn(44, 8, generator=_gen(9))


def _check_shapes(batch: Batch, b: int, k: int) -> None:
    assert batch.anchor.shape == batch.positive.shape == batch.pos_weight.shape == (b,)
    assert batch.negatives.shape == (b, k)
    assert batch.anchor.dtype == batch.positive.dtype == batch.negatives.dtype == torch.long
    assert batch.pos_weight.dtype == torch.float32
    assert all(len(set(row)) == k for row in batch.negatives.tolist())


def _check_room_anchor(batch: Batch) -> None:
    rooms = ROOM_NODES.tolist()
    for anchor, positive, negatives, weight in zip(
        batch.anchor.tolist(), batch.positive.tolist(), batch.negatives.tolist(), batch.pos_weight.tolist()
    ):
        room = rooms.index(anchor)
        assert room != 3  # no training node there
        assert ROOM_OF[positive] == room and weight == pytest.approx(WEIGHT_OF[positive])
        assert all(n in ROOM_OF and ROOM_OF[n] != room for n in negatives)


def test_room_anchor_invariants() -> None:
    batch = _make(RoomAnchorSampler, k=5, batch_size=64).sample(_gen())
    _check_shapes(batch, 64, 5)
    _check_room_anchor(batch)
    assert set(batch.anchor.tolist()) == {40, 41, 42}


def test_room_anchor_max_k_takes_every_outside_node() -> None:
    batch = _make(RoomAnchorSampler, k=12, batch_size=32).sample(_gen())
    _check_room_anchor(batch)
    room0 = batch.anchor == 40
    assert room0.any()
    outside0 = {n for n, r in ROOM_OF.items() if r != 0}
    assert all(set(row) == outside0 for row in batch.negatives[room0].tolist())


def test_object_anchor_invariants() -> None:
    batch = _make(ObjectAnchorSampler, k=2, batch_size=64).sample(_gen())
    _check_shapes(batch, 64, 2)
    for anchor, positive, negatives, weight in zip(
        batch.anchor.tolist(), batch.positive.tolist(), batch.negatives.tolist(), batch.pos_weight.tolist()
    ):
        assert positive == int(ROOM_NODES[ROOM_OF[anchor]]) and weight == pytest.approx(WEIGHT_OF[anchor])
        assert set(negatives) <= set(ROOM_NODES.tolist()) - {positive}
    full = _make(ObjectAnchorSampler, k=3, batch_size=8).sample(_gen())
    for positive, negatives in zip(full.positive.tolist(), full.negatives.tolist()):
        assert set(negatives) == set(ROOM_NODES.tolist()) - {positive}


def test_hard_negative_picks_most_similar_outside_nodes() -> None:
    emb = _embeddings()
    # with the pool covering every training node, the choice is the exact top-k outside the room
    batch = _make(HardNegativeSampler, k=4, batch_size=16, pool=20).sample(_gen(), emb)
    _check_shapes(batch, 16, 4)
    _check_room_anchor(batch)
    sim = torch.nn.functional.cosine_similarity(emb[:, None], emb[None], dim=-1)
    for anchor, negatives in zip(batch.anchor.tolist(), batch.negatives.tolist()):
        room = ROOM_NODES.tolist().index(anchor)
        outside = [n for n, r in ROOM_OF.items() if r != room]
        best = sorted(outside, key=lambda n: -float(sim[anchor, n]))[:4]
        assert set(negatives) == set(best)


def test_hard_negative_small_pool_and_no_grad() -> None:
    emb = _embeddings().requires_grad_()
    batch = _make(HardNegativeSampler, k=3, batch_size=32, pool=6).sample(_gen(), emb)
    _check_shapes(batch, 32, 3)
    _check_room_anchor(batch)
    assert emb.grad is None and not batch.negatives.requires_grad


@pytest.mark.parametrize(
    ("cls", "kwargs"),
    [
        (RoomAnchorSampler, {"k": 5, "batch_size": 16}),
        (ObjectAnchorSampler, {"k": 2, "batch_size": 16}),
        (HardNegativeSampler, {"k": 3, "batch_size": 16, "pool": 8}),
    ],
)
def test_deterministic_per_seed(cls: type, kwargs: dict) -> None:
    sampler = _make(cls, **kwargs)
    first, again, other = (sampler.sample(_gen(seed), _embeddings()) for seed in (0, 0, 1))
    for field in ("anchor", "positive", "negatives", "pos_weight"):
        assert torch.equal(getattr(first, field), getattr(again, field))
    assert not all(torch.equal(getattr(first, f), getattr(other, f)) for f in ("anchor", "positive", "negatives"))


def test_k_too_large_errors() -> None:
    # room 0 holds 8 of 20 training nodes, so only 12 lie outside it
    with pytest.raises(ValueError, match=r"sampling.k=13: expected at most 12, the training nodes outside room 0"):
        _make(RoomAnchorSampler, k=13, batch_size=4)
    with pytest.raises(ValueError, match="sampling.k=4: expected at most 3 negative rooms"):
        _make(ObjectAnchorSampler, k=4, batch_size=4)
    with pytest.raises(ValueError, match="pool"):
        _make(HardNegativeSampler, k=4, batch_size=4, pool=3)
    with pytest.raises(ValueError, match="embeddings"):
        _make(HardNegativeSampler, k=4, batch_size=4, pool=8).sample(_gen())


def test_input_validation() -> None:
    with pytest.raises(ValueError, match="overlap"):
        RoomAnchorSampler(torch.tensor([0, 41, 42, 43]), TRAIN_NODES, TRAIN_ROOM, POS_WEIGHT, k=2, batch_size=2)
    with pytest.raises(ValueError, match="train_node_room"):
        RoomAnchorSampler(ROOM_NODES, TRAIN_NODES, TRAIN_ROOM + 4, POS_WEIGHT, k=2, batch_size=2)
    with pytest.raises(ValueError, match="pos_weight_of"):
        RoomAnchorSampler(ROOM_NODES, TRAIN_NODES, TRAIN_ROOM, POS_WEIGHT[:3], k=2, batch_size=2)
    with pytest.raises(ValueError, match="batch_size"):
        _make(RoomAnchorSampler, k=2, batch_size=0)


def test_a_room_with_one_training_node_is_an_anchor_too() -> None:
    rooms = torch.tensor([0] * 19 + [1])  # room 1 holds node 38 alone
    sampler = RoomAnchorSampler(ROOM_NODES[:2], TRAIN_NODES, rooms, POS_WEIGHT, k=1, batch_size=400)
    batch = sampler.sample(_gen())
    lonely = batch.anchor == 41
    assert 100 < int(lonely.sum()) < 300  # each of the two rooms is half the anchors
    assert set(batch.positive[lonely].tolist()) == {38} and set(batch.negatives[lonely].flatten().tolist()) <= set(range(0, 38, 2))


@pytest.mark.parametrize("cls, extra", [(RoomAnchorSampler, {}), (ObjectAnchorSampler, {}), (HardNegativeSampler, {"pool": 1})])
def test_the_smallest_valid_settings_work(cls: type, extra: dict) -> None:
    batch = _make(cls, k=1, batch_size=1, **extra).sample(_gen(), _embeddings())
    _check_shapes(batch, 1, 1)


@pytest.mark.parametrize("room_nodes, train_nodes, train_room, weight, message", [
    (ROOM_NODES, TRAIN_NODES, TRAIN_ROOM.where(TRAIN_ROOM != 2, 4), POS_WEIGHT, r"train_node_room values must lie in 0\.\.3"),
    (ROOM_NODES, TRAIN_NODES, TRAIN_ROOM.where(TRAIN_ROOM != 2, -1), POS_WEIGHT, "train_node_room values"),
    (ROOM_NODES, TRAIN_NODES.where(TRAIN_NODES != 2, 0), TRAIN_ROOM, POS_WEIGHT, "distinct"),
    (torch.tensor([40, 41, 41, 43]), TRAIN_NODES, TRAIN_ROOM, POS_WEIGHT, "distinct"),
    (ROOM_NODES, TRAIN_NODES, TRAIN_ROOM[:19], POS_WEIGHT, r"train_node_room \(19,\) must be \(20,\)"),
    (ROOM_NODES[None], TRAIN_NODES, TRAIN_ROOM, POS_WEIGHT, r"room_nodes \(1, 4\) must be 1-D"),
    (ROOM_NODES, TRAIN_NODES[None], TRAIN_ROOM, POS_WEIGHT, "train_nodes"),
    (ROOM_NODES[:0], TRAIN_NODES, TRAIN_ROOM, POS_WEIGHT, "at least one room"),
    (ROOM_NODES, TRAIN_NODES[:0], TRAIN_ROOM[:0], POS_WEIGHT[:0], "at least one room and one training node"),
])
def test_each_bad_table_is_named(room_nodes, train_nodes, train_room, weight, message) -> None:
    with pytest.raises(ValueError, match=message):
        RoomAnchorSampler(room_nodes, train_nodes, train_room, weight, k=1, batch_size=1)


def test_k_and_batch_size_must_be_positive() -> None:
    for k, batch_size in ((0, 1), (1, 0)):
        with pytest.raises(ValueError, match=r"k \(\d\) and batch_size \(\d\) must be >= 1"):
            _make(RoomAnchorSampler, k=k, batch_size=batch_size)


def test_random_subset_is_uniform_over_allowed() -> None:
    allowed = torch.tensor([[True, False, True, True, False]]).expand(6000, 5)
    picks = random_subset(allowed, 2, _gen())
    counts = torch.bincount(picks.flatten(), minlength=5)
    assert counts[1] == counts[4] == 0
    assert ((counts[[0, 2, 3]] - 4000).abs() < 200).all()  # each allowed column is in 2/3 of the rows



def test_distinct_below_is_uniform_over_subsets() -> None:
    bound = torch.tensor([5, 3]).repeat(6000)  # rows alternate between 0..4 and 0..2
    picks = distinct_below(bound, 2, _gen())
    assert (picks >= 0).all() and (picks < bound[:, None]).all() and (picks[:, 0] != picks[:, 1]).all()
    pairs = picks.sort(dim=1).values
    for b, n_subsets in ((5, 10), (3, 3)):
        rows = pairs[bound == b]
        counts = torch.bincount(rows[:, 0] * b + rows[:, 1], minlength=b * b)
        counts = counts[counts > 0]
        assert len(counts) == n_subsets  # every 2-subset occurs, and nothing else
        assert ((counts - 6000 / n_subsets).abs() < 0.1 * 6000 / n_subsets).all()


def test_room_anchor_negatives_are_uniform_over_the_outside() -> None:
    batch = _make(RoomAnchorSampler, k=3, batch_size=6000).sample(_gen())
    negatives = batch.negatives[batch.anchor == 40]  # room 0: 12 training nodes lie outside it
    counts = torch.bincount(negatives.flatten(), minlength=40)
    outside = [n for n, r in ROOM_OF.items() if r != 0]
    assert counts.sum() == counts[outside].sum()
    expected = len(negatives) * 3 / 12
    assert ((counts[outside] - expected).abs() < 0.1 * expected).all()


def test_room_anchor_rooms_and_positives_are_uniform() -> None:
    batch = _make(RoomAnchorSampler, k=3, batch_size=6000).sample(_gen())
    rooms = torch.bincount(batch.anchor - 40, minlength=4)
    assert rooms[3] == 0 and ((rooms[:3] - 2000).abs() < 200).all()  # the three rooms with training nodes
    for room in range(3):
        positives = torch.bincount(batch.positive[batch.anchor == 40 + room], minlength=40)
        inside = [n for n, r in ROOM_OF.items() if r == room]
        expected = int(rooms[room]) / len(inside)
        assert positives.sum() == positives[inside].sum()
        assert ((positives[inside] - expected).abs() < 0.2 * expected).all(), (room, positives[inside])


def test_batch_gather_matches_indexing_values_and_gradients() -> None:
    batch = _make(RoomAnchorSampler, k=4, batch_size=9).sample(_gen())
    z = torch.randn(44, 5, generator=_gen(2), requires_grad=True)
    gathered = batch.gather(z)
    indexed = (z[batch.anchor], z[batch.positive], z[batch.negatives])
    assert all(torch.equal(a, b) for a, b in zip(gathered, indexed))
    weights = [torch.randn(t.shape, generator=_gen(i)) for i, t in enumerate(gathered)]
    grad_one = torch.autograd.grad(sum((t * w).sum() for t, w in zip(gathered, weights)), z)[0]
    grad_three = torch.autograd.grad(sum((t * w).sum() for t, w in zip(indexed, weights)), z)[0]
    assert torch.allclose(grad_one, grad_three, atol=1e-6)


def test_compact_batch_reads_the_same_rows() -> None:
    batch = _make(RoomAnchorSampler, k=4, batch_size=9).sample(_gen())
    nodes, compact = batch.compact()
    assert torch.equal(nodes, torch.unique(torch.cat([batch.anchor, batch.positive, batch.negatives.flatten()])))
    z = torch.randn(44, 5, generator=_gen(2))
    assert all(torch.equal(a, b) for a, b in zip(compact.gather(z[nodes]), batch.gather(z)))
    assert torch.equal(compact.pos_weight, batch.pos_weight)


def test_only_hard_negatives_need_embeddings() -> None:
    needs = {cls.__name__: cls.needs_embeddings for cls in (RoomAnchorSampler, ObjectAnchorSampler, HardNegativeSampler)}
    assert needs == {"RoomAnchorSampler": False, "ObjectAnchorSampler": False, "HardNegativeSampler": True}
