"""Seconds per GCN training epoch at CLIPGraphs scale: precomputed CSR adjacency vs PyG vs dense.

Builds a generated graph shaped like the paper's (17 rooms, 269 objects x 15
images, self / same-object / same-room / object-room edges), trains the paper's
model (3 GCN layers d->256->128->64, LeakyReLU 0.2 + dropout 0.4 between, then
Linear 64->128) four ways with identical weights, and prints one table:

  harness  normalisation once (``gcn_normalized_adjacency``) + ``PrecomputedGCNConv``, and
           conv1's propagation of the constant input features (adj @ x) done once too
  no_ax    harness without that: every layer multiplies by the CSR adjacency each epoch
  dense    the same normalised adjacency as a dense (N, N) matrix, every layer
  pyg      ``GCNConv(cached=False, add_self_loops=False)``: normalises and scatters every forward

    python benchmarks/gcn_epoch.py                # paper scale
    python benchmarks/gcn_epoch.py --smoke        # tiny graph, seconds
"""
from __future__ import annotations

import argparse
import copy
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import torch
from torch import Tensor
from torch_geometric.nn import GCNConv

from cg.graph.adjacency import csr_transpose, gcn_normalized_adjacency
from cg.model.layers import PrecomputedGCNConv, propagate

HIDDEN = (256, 128, 64)
OUT_DIM = 128
MAX_OUTPUT_DIFF = 1e-4


@dataclass
class SyntheticGraph:
    """Object nodes ``0..objects*images-1`` (object-major), then room nodes; edges symmetric, self edges explicit."""

    x: Tensor  # (N, dim) float32
    edge_index: Tensor  # (2, E) long
    edge_weight: Tensor  # (E,) float32
    node_room: Tensor  # (N_obj,) GT room of each object node
    num_rooms: int
    edge_counts: dict[str, int]

    @property
    def num_nodes(self) -> int:
        return self.x.size(0)


def room_assignment(objects: int, rooms: int, generator: torch.Generator) -> Tensor:
    """``(objects,)`` room per object with unequal room sizes (Dirichlet(3) shares), every room non-empty."""
    # A sum of 3 Exp(1) draws is Gamma(3); normalised Gammas are Dirichlet(3) (multinomial normalises).
    shares = -torch.rand(rooms, 3, generator=generator).log().sum(dim=1)
    room = torch.multinomial(shares, objects, replacement=True, generator=generator)
    # The first `rooms` objects seed each room once, so no room is left without objects.
    room[: min(rooms, objects)] = torch.randperm(rooms, generator=generator)[: min(rooms, objects)]
    return room


def _symmetric(src: Tensor, dst: Tensor, weight: Tensor) -> tuple[Tensor, Tensor]:
    return torch.stack([torch.cat([src, dst]), torch.cat([dst, src])]), torch.cat([weight, weight])


def generate_graph(
    objects: int = 269, images_per_object: int = 15, rooms: int = 17, dim: int = 1024, seed: int = 0
) -> SyntheticGraph:
    """A random graph with the paper's node counts and edge types (weights as in ``cg.graph.edges``)."""
    generator = torch.Generator().manual_seed(seed)
    room = room_assignment(objects, rooms, generator)
    node_object = torch.arange(objects).repeat_interleave(images_per_object)
    n_obj = node_object.numel()
    num_nodes = n_obj + rooms
    # Each unordered object-object pair once (i < j), mirrored below.
    src, dst = torch.triu_indices(n_obj, n_obj, offset=1)
    same_object = node_object[src] == node_object[dst]
    same_room = ~same_object & (room[node_object[src]] == room[node_object[dst]])
    pair_weight = 0.5 + 0.2 * torch.rand(int(same_room.sum()), generator=generator)
    obj_nodes, room_nodes = torch.meshgrid(torch.arange(n_obj), torch.arange(n_obj, num_nodes), indexing="ij")
    parts = {
        "same_object": _symmetric(src[same_object], dst[same_object], torch.ones(int(same_object.sum()))),
        "same_room": _symmetric(src[same_room], dst[same_room], pair_weight),
        "object_room": _symmetric(
            obj_nodes.flatten(), room_nodes.flatten(), torch.rand(n_obj * rooms, generator=generator)
        ),
        "self": (torch.arange(num_nodes).repeat(2, 1), torch.ones(num_nodes)),
    }
    return SyntheticGraph(
        x=torch.randn(num_nodes, dim, generator=generator),
        edge_index=torch.cat([index for index, _ in parts.values()], dim=1),
        edge_weight=torch.cat([weight for _, weight in parts.values()]),
        node_room=room[node_object],
        num_rooms=rooms,
        edge_counts={name: index.size(1) for name, (index, _) in parts.items()},
    )


class GCNStack(torch.nn.Module):
    """conv1..conv3 (LeakyReLU 0.2 + dropout 0.4 after each) then ``head``: (N, dim) -> (N, 128)."""

    def __init__(self, conv: Callable[[int, int], torch.nn.Module], in_dim: int) -> None:
        super().__init__()
        dims = (in_dim, *HIDDEN)
        self.conv1, self.conv2, self.conv3 = (conv(a, b) for a, b in zip(dims[:-1], dims[1:]))
        self.head = torch.nn.Linear(HIDDEN[-1], OUT_DIM)
        self.act = torch.nn.LeakyReLU(0.2)
        self.dropout = torch.nn.Dropout(0.4)

    def forward(self, x: Tensor, first: Sequence, rest: Sequence) -> Tensor:
        """``first`` / ``rest``: what conv1 / conv2-3 take after their input (graph tensors)."""
        x = self.dropout(self.act(self.conv1(x, *first)))
        for conv in (self.conv2, self.conv3):
            x = self.dropout(self.act(conv(x, *rest)))
        return self.head(x)


class Variant(NamedTuple):
    """A model with its input and the graph arguments its convolutions take after their input."""

    model: GCNStack
    x: Tensor
    first: tuple  # conv1's graph arguments
    rest: tuple  # conv2's and conv3's
    setup_s: float  # one-off graph preprocessing


def room_loss(out: Tensor, node_room: Tensor, train_rows: Tensor) -> Tensor:
    """Cross-entropy of object-node vs room-node embedding similarities on the training object rows."""
    n_obj = node_room.numel()
    logits = out[train_rows] @ out[n_obj:].T
    return torch.nn.functional.cross_entropy(logits, node_room[train_rows])


def time_training(variant: Variant, data: SyntheticGraph, epochs: int, seed: int) -> dict[str, float]:
    """Seconds per epoch over ``epochs`` after one warm-up: mean total, min total, mean forward(+loss), mean backward+step."""
    model = variant.model
    torch.manual_seed(seed)
    train_rows = torch.randperm(data.node_room.numel())[: int(0.8 * data.node_room.numel())]
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-3)
    model.train()
    forward_s, backward_s = [], []
    for _ in range(epochs + 1):
        start = time.perf_counter()
        optimizer.zero_grad(set_to_none=True)
        loss = room_loss(model(variant.x, variant.first, variant.rest), data.node_room, train_rows)
        middle = time.perf_counter()
        loss.backward()
        optimizer.step()
        forward_s.append(middle - start)
        backward_s.append(time.perf_counter() - middle)
    totals = [f + b for f, b in zip(forward_s[1:], backward_s[1:])]
    return {
        "epoch_s": sum(totals) / epochs,
        "min_s": min(totals),
        "forward_s": sum(forward_s[1:]) / epochs,
        "backward_s": sum(backward_s[1:]) / epochs,
    }


def build_variants(data: SyntheticGraph) -> dict[str, Variant]:
    """All variants, each model carrying pyg's initial weights (loaded by name)."""
    dim = data.x.size(1)
    pyg = GCNStack(lambda a, b: GCNConv(a, b, cached=False, add_self_loops=False), dim)
    start = time.perf_counter()
    adj = gcn_normalized_adjacency(data.edge_index, data.edge_weight, data.num_nodes)
    normalise_s = time.perf_counter() - start
    if not torch.allclose(csr_transpose(adj).to_dense(), adj.to_dense(), atol=1e-7):
        raise ValueError("generated graph is not symmetric; pass csr_transpose(adj) as adj_t")
    start = time.perf_counter()
    # The input features are constant, so conv1's propagation adj @ x is done once, not per epoch.
    ax = propagate(adj, data.x)
    propagate_x_s = time.perf_counter() - start
    models = {name: GCNStack(PrecomputedGCNConv, dim) for name in ("harness", "no_ax", "dense")}
    for model in models.values():
        model.load_state_dict(pyg.state_dict())
    dense = adj.to_dense()
    edges = (data.edge_index, data.edge_weight)
    # adj_t = adj: the graph is symmetric (checked above), so backward reuses the matrix.
    return {
        "harness": Variant(models["harness"], ax, (None,), (adj, adj), normalise_s + propagate_x_s),
        "no_ax": Variant(models["no_ax"], data.x, (adj, adj), (adj, adj), normalise_s),
        "dense": Variant(models["dense"], data.x, (dense,), (dense,), normalise_s),
        "pyg": Variant(pyg, data.x, edges, edges, 0.0),
    }


def output_diffs(variants: dict[str, Variant]) -> dict[str, float]:
    """Max |eval-mode output - pyg's| per variant, all with the same weights."""
    outputs = {}
    with torch.no_grad():
        for name, v in variants.items():
            outputs[name] = v.model.eval()(v.x, v.first, v.rest)
    return {name: (out - outputs["pyg"]).abs().max().item() for name, out in outputs.items() if name != "pyg"}


def profile_harness(variant: Variant, data: SyntheticGraph, seed: int) -> None:
    """Print the top operators (self CPU time) of 3 harness epochs."""
    with torch.profiler.profile() as prof:
        time_training(variant, data, 3, seed)
    print(prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=12))


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--objects", type=int, default=269)
    parser.add_argument("--images-per-object", type=int, default=15)
    parser.add_argument("--rooms", type=int, default=17)
    parser.add_argument("--dim", type=int, default=1024)
    parser.add_argument("--epochs", type=int, default=10, help="timed epochs per variant (after 1 warm-up)")
    parser.add_argument("--pyg-epochs", type=int, default=3, help="timed epochs for pyg (~4 s each at paper scale)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--profile", action="store_true", help="also print the harness's top operators")
    parser.add_argument("--smoke", action="store_true", help="tiny graph (6 objects x 3 images, 3 rooms, dim 16)")
    args = parser.parse_args(argv)
    if args.smoke:
        args.objects, args.images_per_object, args.rooms, args.dim = 6, 3, 3, 16
        args.epochs = args.pyg_epochs = 2
    return args


def print_report(data: SyntheticGraph, timings: dict[str, dict[str, float]], diffs: dict[str, float]) -> None:
    counts = ", ".join(f"{name} {count:,}" for name, count in data.edge_counts.items())
    print(f"graph: {data.num_nodes:,} nodes, {data.edge_index.size(1):,} directed edges ({counts}); "
          f"dim {data.x.size(1)}; torch threads {torch.get_num_threads()}")
    base = timings["harness"]["epoch_s"]
    print(f"{'variant':<8} {'s/epoch':>8} {'min':>8} {'forward':>8} {'bwd+step':>8} {'setup s':>8} "
          f"{'/harness':>8} {'|out-pyg|':>9}")
    for name, t in timings.items():
        diff = f"{diffs[name]:.1e}" if name in diffs else "-"
        print(f"{name:<8} {t['epoch_s']:>8.4f} {t['min_s']:>8.4f} {t['forward_s']:>8.4f} {t['backward_s']:>8.4f} "
              f"{t['setup_s']:>8.3f} {t['epoch_s'] / base:>8.1f} {diff:>9}")
    print(f"speedup (mean s/epoch): pyg/harness {timings['pyg']['epoch_s'] / base:.1f}x, "
          f"dense/harness {timings['dense']['epoch_s'] / base:.1f}x, no_ax/harness "
          f"{timings['no_ax']['epoch_s'] / base:.2f}x; max |output diff| {max(diffs.values()):.1e} "
          f"({'ok' if max(diffs.values()) <= MAX_OUTPUT_DIFF else 'FAIL'}, limit {MAX_OUTPUT_DIFF})")


def main(argv: Sequence[str] | None = None) -> dict[str, object]:
    """Run the benchmark, print the table, return ``{"timings": ..., "diffs": ..., "edges": E}``."""
    args = parse_args(argv)
    data = generate_graph(args.objects, args.images_per_object, args.rooms, args.dim, args.seed)
    variants = build_variants(data)
    initial = {name: copy.deepcopy(variant.model.state_dict()) for name, variant in variants.items()}
    timings = {}
    # pyg last: its GB-sized message tensors leave the allocator in a state that slows later runs.
    for name, variant in variants.items():
        epochs = args.pyg_epochs if name == "pyg" else args.epochs
        timings[name] = time_training(variant, data, epochs, args.seed) | {"setup_s": variant.setup_s}
    for name, variant in variants.items():
        variant.model.load_state_dict(initial[name])
    diffs = output_diffs(variants)
    print_report(data, timings, diffs)
    if args.profile:
        profile_harness(variants["harness"], data, args.seed)
    if max(diffs.values()) > MAX_OUTPUT_DIFF:
        raise SystemExit(f"outputs disagree by more than {MAX_OUTPUT_DIFF}")
    return {"timings": timings, "diffs": diffs, "edges": data.edge_index.size(1)}


if __name__ == "__main__":
    main()
