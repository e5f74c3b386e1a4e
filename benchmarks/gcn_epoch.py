"""Seconds per CLIPGraphs training epoch at paper scale: the harness vs PyG's default path vs dense.

Builds a generated graph with the paper's node counts (269 objects x 15 image nodes, 17 rooms,
1024-d features) through the harness's own ``build_graph`` and ``conf/edges/paper.yaml`` (random
soft scores stand in for Housekeep's), then times the harness's own epoch (``cg.train.loop.train_step``:
forward, room-anchor sampling, the paper's loss, backward, Adam) with four ways of running the
``model=gcn`` network, all from the same initial weights:

  harness  what ``cg.run`` uses: the normalised adjacency once per graph, its same-room cliques as
           dense blocks (``cg.graph.blocks``), conv1's ``adj @ x`` once, the layers' products on
           oneDNN (``cg.model.gemm``), ``cg.model.layers.Dropout``, the last propagation on the
           sampled rows only
  csr      the same without dense blocks: the whole adjacency as one CSR matrix (transpose kept)
  dense    the adjacency as a dense (N, N) matrix in every layer, ``nn.Dropout``
  pyg      ``GCNConv(normalize=True, add_self_loops=False)`` on the edge list, ``nn.Dropout``: PyG's
           default path, normalising and scattering over every edge in every forward

All four share the rest of the step (sampler, loss, fused Adam). It prints per variant the mean
s/epoch (the target's measure), the median and the min, the ratios of means, and the max
|output - pyg| (eval mode, same weights).

    python benchmarks/gcn_epoch.py            # paper scale, ~40 s
    python benchmarks/gcn_epoch.py --smoke    # tiny graph, seconds
"""
from __future__ import annotations

import argparse
import copy
import statistics
import time
from collections.abc import Sequence

import torch
from hydra.utils import instantiate
from torch import nn
from torch_geometric.data import Data
from torch_geometric.nn import GCNConv

from cg.graph.build import KnowledgeGraph, build_graph, clique_order, to_data
from cg.graph.edges import EdgeTable
from cg.model.encoders import GCNEncoder
from cg.sweep.compose import compose_full, task_config
from cg.train.loop import adam, loss_function, sampler_for, train_step

MAX_OUTPUT_DIFF = 1e-4
TARGET_S, TARGET_SPEEDUP = 0.05, 50.0  # issue 3's goal on the 2-core CPU


class DenseGCN(GCNEncoder):
    """``model=gcn`` with a dense adjacency in every layer and stock dropout."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.dropout = nn.Dropout(self.dropout.p)

    def activated(self, conv, x, data, rows=None):  # every layer propagates x: no conv1 on adj @ x
        return self.act(self.propagate(conv, x, data, rows))

    def propagate(self, conv, x, data, rows=None):
        out = conv(x, data.adj)
        return out if rows is None else out[rows]


class PygGCN(DenseGCN):
    """``model=gcn`` on PyG's ``GCNConv`` (same parameter names, so the weights load by name)."""

    def layer(self, in_dim, out_dim):
        return GCNConv(in_dim, out_dim, add_self_loops=False, normalize=True, cached=False)

    def propagate(self, conv, x, data, rows=None):
        out = conv(x, data.edge_index, data.edge_weight)
        return out if rows is None else out[rows]


def generate(objects: int, images: int, rooms: int, dim: int, seed: int, overrides: Sequence[str] = ()):
    """A paper-shaped ``KnowledgeGraph`` and the composed config (``conf/`` defaults, ``edges=paper``)."""
    cfg = task_config(compose_full([f"seed={seed}", "edges=paper", "model=gcn", *overrides]))
    generator = torch.Generator().manual_seed(seed)
    shares = torch.rand(rooms, generator=generator) + 0.5  # unequal room sizes
    object_room = torch.multinomial(shares, objects, replacement=True, generator=generator)
    object_room[: min(rooms, objects)] = torch.randperm(rooms, generator=generator)[:objects]  # none empty
    node_object = torch.arange(objects).repeat_interleave(images)
    node_object = node_object[clique_order(object_room[node_object])]  # as cg.train.trainer.make_graph does
    pos, neg = torch.rand(2, objects, rooms, generator=generator).numpy()
    x_objects = torch.randn(len(node_object), dim, generator=generator)
    x_rooms = torch.randn(rooms, dim, generator=generator)
    graph = build_graph(x_objects, node_object, object_room, x_rooms, pos, neg, cfg.edges, generator)
    return graph, cfg


def variants(graph: KnowledgeGraph, cfg, dim: int) -> dict[str, tuple[nn.Module, KnowledgeGraph]]:
    """Each variant's model (same initial weights) and the graph in the form it takes."""
    data = graph.data
    table = EdgeTable(data.edge_index[0], data.edge_index[1], data.edge_weight, data.edge_type)
    csr = to_data(data.x, table)
    dense = Data(x=data.x, edge_index=data.edge_index, edge_weight=data.edge_weight, adj=csr.adj.to_dense())
    harness = instantiate(cfg.model.net, in_dim=dim)
    models = {"harness": harness, "csr": copy.deepcopy(harness),
              "dense": instantiate(cfg.model.net, in_dim=dim, _target_=f"{__name__}.DenseGCN"),
              "pyg": instantiate(cfg.model.net, in_dim=dim, _target_=f"{__name__}.PygGCN")}
    for model in models.values():
        model.load_state_dict(harness.state_dict())
    graphs = {"harness": data, "csr": csr, "dense": dense, "pyg": data}
    return {name: (models[name], _with_data(graph, graphs[name])) for name in models}


def _with_data(graph: KnowledgeGraph, data: Data) -> KnowledgeGraph:
    return KnowledgeGraph(data, graph.node_object, graph.node_room, graph.room_nodes, graph.pos_weight, graph.counts)


def time_epochs(model: nn.Module, graph: KnowledgeGraph, cfg, epochs: int, warmup: int) -> dict[str, float]:
    """Mean, median and min seconds of ``epochs`` harness training steps, after ``warmup`` untimed ones.

    Each variant runs alone, as a training run would: taking turns step by step, the dense variant's
    64 MB matrix would evict the others' working sets from the CPU cache between their steps. The
    first steps of a run pay one-time costs (allocator growth, oneDNN's kernel setup, caches): up to
    1.6x a steady step here, while a training run takes 100+ steps.
    """
    generator = torch.Generator().manual_seed(cfg.seed)
    torch.manual_seed(cfg.seed)
    sampler = sampler_for(cfg.sampling, graph)
    loss_fn = loss_function(cfg.loss)
    optimizer = adam(model, cfg.train)
    seconds = []
    for _ in range(warmup + epochs):
        start = time.perf_counter()
        train_step(model, graph, sampler, loss_fn, optimizer, generator)
        seconds.append(time.perf_counter() - start)
    timed = seconds[warmup:]
    return {"epoch_s": statistics.mean(timed), "median_s": statistics.median(timed), "min_s": min(timed)}


def output_diffs(runs: dict[str, tuple[nn.Module, KnowledgeGraph]], states: dict[str, dict]) -> dict[str, float]:
    """Max |eval-mode output - pyg's| per variant, every model back at the same initial weights."""
    outputs = {}
    with torch.no_grad():
        for name, (model, graph) in runs.items():
            model.load_state_dict(states[name])
            outputs[name] = model.eval()(graph.data)
    return {name: (out - outputs["pyg"]).abs().max().item() for name, out in outputs.items() if name != "pyg"}


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--objects", type=int, default=269)
    parser.add_argument("--images-per-object", type=int, default=15)
    parser.add_argument("--rooms", type=int, default=17)
    parser.add_argument("--dim", type=int, default=1024)
    parser.add_argument("--epochs", type=int, default=30, help="timed epochs per variant")
    parser.add_argument("--warmup", type=int, default=5, help="untimed epochs before them (pyg: 1)")
    parser.add_argument("--pyg-epochs", type=int, default=3, help="timed epochs for pyg (seconds each at paper scale)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--smoke", action="store_true", help="tiny graph (6 objects x 3 images, 3 rooms, dim 16)")
    args = parser.parse_args(argv)
    if args.smoke:
        args.objects, args.images_per_object, args.rooms, args.dim = 6, 3, 3, 16
        args.epochs = args.pyg_epochs = 2
        args.warmup = 1
    return args


def gemm_gflops(n: int, dim: int, out: int = 256, repeats: int = 10) -> float:
    """The machine's float32 rate for conv1's product, ``(n, dim) @ (dim, out)`` on ``torch.mm``, median of
    ``repeats``: a shared VM's speed wanders between runs, and this shows how fast it was during this one."""
    generator = torch.Generator().manual_seed(0)
    a, b = torch.randn(n, dim, generator=generator), torch.randn(dim, out, generator=generator)
    seconds = []
    for _ in range(repeats + 1):
        start = time.perf_counter()
        a @ b
        seconds.append(time.perf_counter() - start)
    return 2 * n * dim * out / statistics.median(seconds[1:]) / 1e9


def print_report(graph: KnowledgeGraph, dim: int, timings: dict[str, dict], diffs: dict[str, float]) -> None:
    counts = ", ".join(f"{k.removeprefix('edges_')} {v:,}" for k, v in graph.counts.items() if k.startswith("edges_"))
    print(f"graph: {graph.data.num_nodes:,} nodes, edges {counts}; dim {dim}; torch threads {torch.get_num_threads()}; "
          f"machine: conv1-shaped float32 torch.mm at {gemm_gflops(graph.data.num_nodes, dim):.0f} GFLOP/s")
    base = timings["harness"]["epoch_s"]
    print(f"{'variant':<8} {'s/epoch':>8} {'median':>8} {'min':>8} {'/harness':>9} {'|out-pyg|':>9}")
    for name, t in timings.items():
        diff = f"{diffs[name]:.1e}" if name in diffs else "-"
        print(f"{name:<8} {t['epoch_s']:>8.4f} {t['median_s']:>8.4f} {t['min_s']:>8.4f} {t['epoch_s'] / base:>9.1f} {diff:>9}")
    speedup, worst = timings["pyg"]["epoch_s"] / base, max(diffs.values())
    print(f"harness {base:.4f} s/epoch (target <= {TARGET_S}: {'met' if base <= TARGET_S else 'NOT met'}); "
          f"pyg/harness {speedup:.1f}x (target >= {TARGET_SPEEDUP:.0f}x: {'met' if speedup >= TARGET_SPEEDUP else 'NOT met'}); "
          f"dense/harness {timings['dense']['epoch_s'] / base:.1f}x, csr/harness {timings['csr']['epoch_s'] / base:.2f}x; "
          f"max |output diff| {worst:.1e} ({'ok' if worst <= MAX_OUTPUT_DIFF else 'FAIL'}, limit {MAX_OUTPUT_DIFF})")


def main(argv: Sequence[str] | None = None) -> dict[str, object]:
    """Run the benchmark, print the table, return ``{"timings": ..., "diffs": ...}``."""
    args = parse_args(argv)
    overrides = ["sampling.k=2"] if args.smoke else []  # 3 rooms leave too few negatives for the paper's K
    graph, cfg = generate(args.objects, args.images_per_object, args.rooms, args.dim, args.seed, overrides)
    runs = variants(graph, cfg, args.dim)
    states = {name: copy.deepcopy(model.state_dict()) for name, (model, _) in runs.items()}
    # pyg last: its GB-sized message tensors leave the allocator in a state that slows later runs
    timings = {name: time_epochs(model, g, cfg, *((args.pyg_epochs, 1) if name == "pyg" else (args.epochs, args.warmup)))
               for name, (model, g) in runs.items()}
    diffs = output_diffs(runs, states)
    print_report(graph, args.dim, timings, diffs)
    if max(diffs.values()) > MAX_OUTPUT_DIFF:
        raise SystemExit(f"outputs disagree by more than {MAX_OUTPUT_DIFF}")
    return {"timings": timings, "diffs": diffs}


if __name__ == "__main__":
    main()
