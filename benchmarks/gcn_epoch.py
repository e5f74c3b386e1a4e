"""Seconds per CLIPGraphs training epoch at the paper's scale and larger: the harness in float32 and in
bfloat16 vs PyG's default path vs a dense adjacency, in one run.

A generated graph with the paper's counts (269 objects x 15 image nodes, 17 rooms, 1024-d features), or
``--scale S`` times the images per object (S=10: 40,367 nodes, ~100 M same-room edges), built by the
harness's ``build_graph`` with ``conf/edges/paper.yaml`` (random soft scores stand in for Housekeep's).
Each variant runs the harness's epoch (``cg.train.loop.train_step``: forward, room-anchor sampling, the
paper's loss, backward, Adam) on the ``model=gcn`` network, all from the same initial weights:

  fp32     what ``cg.run`` uses: the normalised adjacency once per graph, its same-room cliques as dense
           blocks (``cg.graph.cliques``, ``cg.graph.blocks``), conv1's ``adj @ x`` once, the layers'
           products on oneDNN (``cg.model.gemm``), ``cg.model.layers.Dropout``, the last propagation on
           the sampled rows only
  bf16     the same with ``train.precision=bf16`` (``cg.train.precision``)
  csr      fp32 without dense blocks: the whole adjacency as one CSR matrix (transpose kept)
  dense    the adjacency as a dense (N, N) matrix in every layer, ``nn.Dropout``
  pyg      ``GCNConv(normalize=True, add_self_loops=False)`` on the edge list, ``nn.Dropout``: PyG's
           default path, normalising and scattering over every edge in every forward

csr, dense and pyg need the edge list (108 M edges at S=10): each runs only where its estimated memory
fits ``--memory-gb`` (null otherwise). Per scale it prints the mean s/epoch (the goals' measure), median,
min, ratios, the max |output - pyg| (eval mode, same weights), bf16's largest output difference from fp32
relative to the output's largest value, and the peak RSS of the harness's part and of the whole scale;
several scales in one run are compared with the first.

    python benchmarks/gcn_epoch.py                            # paper scale, ~40 s
    python benchmarks/gcn_epoch.py --scale 1 10 --json out.json
    python benchmarks/gcn_epoch.py --smoke                    # tiny graph, seconds
"""
from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import os
import statistics
import time
from collections.abc import Sequence
from pathlib import Path

import cg  # noqa: F401  (first: it quiets torch_geometric's import-time warning)
import torch
from hydra.utils import instantiate
from torch import nn
from torch_geometric.data import Data
from torch_geometric.nn import GCNConv

from cg.graph.build import KnowledgeGraph, build_graph, clique_order, to_data
from cg.graph.edges import EdgeTable
from cg.model.encoders import GCNEncoder
from cg.model.gemm import bf16_gemm_native
from cg.sweep.compose import compose_full, task_config
from cg.train.loop import adam, loss_function, sampler_for, train_step
from cg.train.memory import keep_freed_memory
from cg.train.precision import autocast, lowered

MAX_OUTPUT_DIFF, MAX_BF16_REL_DIFF = 1e-4, 0.05
# the goals on the 2-core CPU: scale 1's bf16 epoch and its share of fp32's; scale S <= 1.2 S x scale 1; RSS
TARGET_BF16_S, TARGET_BF16_SHARE, TARGET_GROWTH_PER_SCALE, TARGET_RSS_MB = 0.015, 1 / 3, 1.2, 6144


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


def generate(objects: int, images: int, rooms: int, dim: int, seed: int, overrides: Sequence[str] = (),
             edge_list: bool = False):
    """A paper-shaped ``KnowledgeGraph`` and the composed config (``conf/`` defaults, ``edges=paper``);
    with ``edge_list`` the same graph with its edge list (what PyG and the references need)."""
    cfg = task_config(compose_full([f"seed={seed}", "edges=paper", "model=gcn", f"arch.dim={dim}", *overrides]))
    generator = torch.Generator().manual_seed(seed)
    shares = torch.rand(rooms, generator=generator) + 0.5  # unequal room sizes
    object_room = torch.multinomial(shares, objects, replacement=True, generator=generator)
    object_room[: min(rooms, objects)] = torch.randperm(rooms, generator=generator)[:objects]  # none empty
    node_object = torch.arange(objects).repeat_interleave(images)
    node_object = node_object[clique_order(object_room[node_object])]  # as cg.train.trainer.make_graph does
    pos, neg = torch.rand(2, objects, rooms, generator=generator).numpy()
    x_objects = torch.randn(len(node_object), dim, generator=generator)
    x_rooms = torch.randn(rooms, dim, generator=generator)
    graph = build_graph(x_objects, node_object, object_room, x_rooms, pos, neg, cfg.edges, generator, edge_list)
    return graph, cfg


def references(shape: tuple, graph: KnowledgeGraph, cfg, memory_gb: float) -> dict[str, tuple[nn.Module, KnowledgeGraph]]:
    """The variants that need the edge list, each with the graph of ``generate(*shape)`` in the form it
    takes, where its memory (estimated: PyG's per-edge messages, the dense matrix, CSR copies) fits."""
    n, edges = graph.data.num_nodes, graph.counts["edges_total"]
    listing = edges * 200  # bytes: the edge table, its COO, sorted and CSR copies, while building
    estimate_gb = {"csr": listing / 1e9, "dense": (listing + n * n * 4 * 3) / 1e9, "pyg": (listing + edges * 2100) / 1e9}
    fits = [name for name, gb in estimate_gb.items() if gb <= memory_gb]
    if not fits:
        return {}
    listed, _ = generate(*shape, edge_list=True)
    data = listed.data
    table = EdgeTable(data.edge_index[0], data.edge_index[1], data.edge_weight, data.edge_type)
    forms = {"csr": lambda: to_data(data.x, table), "pyg": lambda: data,
             "dense": lambda: Data(x=data.x, edge_index=data.edge_index, edge_weight=data.edge_weight,
                                   adj=data.adj.to_dense())}
    targets = {"csr": None, "dense": f"{__name__}.DenseGCN", "pyg": f"{__name__}.PygGCN"}
    out = {}
    for name in fits:
        kwargs = {"_target_": targets[name]} if targets[name] else {}
        out[name] = (instantiate(cfg.model.net, **kwargs), dataclasses.replace(graph, data=forms[name]()))
    return out


def time_epochs(model: nn.Module, graph: KnowledgeGraph, cfg, epochs: int, warmup: int,
                precision: str = "fp32") -> dict[str, float]:
    """Mean, median and min seconds of ``epochs`` harness training steps in ``precision``, after
    ``warmup`` untimed ones.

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
    graph = lowered(graph, precision)  # once per graph, as cg.train.loop.fit does
    seconds = []
    for _ in range(warmup + epochs):
        start = time.perf_counter()
        train_step(model, graph, sampler, loss_fn, optimizer, generator, precision)
        seconds.append(time.perf_counter() - start)
    timed = seconds[warmup:]
    return {"epoch_s": statistics.mean(timed), "median_s": statistics.median(timed), "min_s": min(timed)}


@torch.no_grad()
def output_of(model: nn.Module, graph: KnowledgeGraph, state: dict, precision: str = "fp32") -> torch.Tensor:
    """Eval-mode output at the initial weights ``state``, the forward in ``precision``."""
    model.load_state_dict(state)
    with autocast(precision, graph.data.x.device):
        return model.eval()(lowered(graph, precision).data).float()


def peak_rss_mb(reset: bool = False) -> float | None:
    """The process's peak resident memory (VmHWM) since the last reset, in MB; ``reset`` starts anew
    (Linux's clear_refs); None where /proc does not tell."""
    try:
        if reset:
            Path("/proc/self/clear_refs").write_text("5")
        status = Path("/proc/self/status").read_text().splitlines()
        return next(int(line.split()[1]) for line in status if line.startswith("VmHWM")) / 1024
    except (OSError, StopIteration):
        return None


def run_scale(args: argparse.Namespace, scale: int) -> dict[str, object]:
    """Everything measured at one scale, as the JSON record."""
    overrides = ["sampling.k=2"] if args.smoke else []  # 3 rooms leave too few negatives for the paper's K
    peak_rss_mb(reset=True)
    shape = (args.objects, args.images_per_object * scale, args.rooms, args.dim, args.seed, overrides)
    graph, cfg = generate(*shape)
    harness = instantiate(cfg.model.net)
    state = copy.deepcopy(harness.state_dict())
    timings = {}
    for precision in ("fp32", "bf16"):
        harness.load_state_dict(state)
        timings[precision] = time_epochs(harness, graph, cfg, args.epochs, args.warmup, precision)
    outputs = {p: output_of(harness, graph, state, p) for p in ("fp32", "bf16")}
    harness_rss = peak_rss_mb()
    # pyg last: its GB-sized message tensors leave the allocator in a state that slows later runs
    runs = references(shape, graph, cfg, args.memory_gb)
    for name, (model, g) in runs.items():
        model.load_state_dict(state)
        timings[name] = time_epochs(model, g, cfg, *((args.pyg_epochs, 1) if name == "pyg" else (args.epochs, args.warmup)))
    diffs = {}
    if "pyg" in runs:
        reference = output_of(*runs["pyg"], state)
        diffs = {name: (out - reference).abs().max().item() for name, out in
                 [("fp32", outputs["fp32"])] + [(n, output_of(*runs[n], state)) for n in runs if n != "pyg"]}
    bf16_rel = ((outputs["bf16"] - outputs["fp32"]).abs().max() / outputs["fp32"].abs().max()).item()
    seconds = lambda name: timings[name]["epoch_s"] if name in timings else None
    return {"scale": scale, "nodes": graph.data.num_nodes, "edges": graph.counts["edges_total"],
            "harness_fp32_s": seconds("fp32"), "harness_bf16_s": seconds("bf16"), "pyg_s": seconds("pyg"),
            "csr_s": seconds("csr"), "dense_s": seconds("dense"), "timings": timings, "max_diff_vs_pyg": diffs,
            "bf16_rel_diff": bf16_rel, "harness_peak_rss_mb": harness_rss, "peak_rss_mb": peak_rss_mb(),
            "torch_threads": torch.get_num_threads(), "load_average": os.getloadavg(),
            "cpu_capability": torch.backends.cpu.get_cpu_capability(), "bf16_native": bf16_gemm_native(),
            "gemm_gflops": {d: gemm_gflops(graph.data.num_nodes, args.dim, d) for d in ("fp32", "bf16")}}


def gemm_gflops(n: int, dim: int, precision: str, out: int = 256, repeats: int = 10) -> float:
    """The machine's rate for conv1's product, ``(n, dim) @ (dim, out)`` on ``torch.mm`` in ``precision``,
    median of ``repeats``: a shared VM's speed wanders between runs, and this shows it during this one."""
    generator = torch.Generator().manual_seed(0)
    dtype = torch.bfloat16 if precision == "bf16" else torch.float32
    a, b = (torch.randn(*shape, generator=generator).to(dtype) for shape in ((n, dim), (dim, out)))
    seconds = []
    for _ in range(repeats + 1):
        start = time.perf_counter()
        a @ b
        seconds.append(time.perf_counter() - start)
    return 2 * n * dim * out / statistics.median(seconds[1:]) / 1e9


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scale", type=int, nargs="+", default=[1], help="images per object = 15 x S; several: one run")
    parser.add_argument("--json", type=Path, default=None, help="write the records (one per scale) here")
    parser.add_argument("--memory-gb", type=float, default=6.0, help="skip references estimated to need more")
    parser.add_argument("--objects", type=int, default=269)
    parser.add_argument("--images-per-object", type=int, default=15, help="at scale 1")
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
        args.epochs, args.pyg_epochs, args.warmup = 2, 2, 1
    return args


def print_scale(record: dict) -> None:
    t, diffs = record["timings"], record["max_diff_vs_pyg"]
    bf16 = "on the CPU's bfloat16 instructions" if record["bf16_native"] else "emulated: no bfloat16 instructions"
    print(f"scale {record['scale']}: {record['nodes']:,} nodes, {record['edges']:,} edges; torch threads "
          f"{record['torch_threads']}; load average {' '.join(f'{x:.2f}' for x in record['load_average'])}; "
          f"conv1-shaped torch.mm: fp32 {record['gemm_gflops']['fp32']:.0f}, bf16 {record['gemm_gflops']['bf16']:.0f} GFLOP/s "
          f"(bf16 {bf16}, {record['cpu_capability']})")
    print(f"{'variant':<8} {'s/epoch':>8} {'median':>8} {'min':>8} {'/fp32':>7} {'|out-pyg|':>9}")
    for name, v in t.items():
        diff = f"{diffs[name]:.1e}" if name in diffs else "-"
        print(f"{name:<8} {v['epoch_s']:>8.4f} {v['median_s']:>8.4f} {v['min_s']:>8.4f} "
              f"{v['epoch_s'] / t['fp32']['epoch_s']:>7.2f} {diff:>9}")
    skipped = [n for n in ("csr", "dense", "pyg") if n not in t]
    rss = lambda mb: "-" if mb is None else f"{mb:,.0f} MB"
    print(f"{'(not run, over --memory-gb: ' + ', '.join(skipped) + ') ' if skipped else ''}"
          f"bf16 output vs fp32: {record['bf16_rel_diff']:.1e} of its largest value; peak RSS: harness "
          f"{rss(record['harness_peak_rss_mb'])}, whole scale {rss(record['peak_rss_mb'])}")


def print_goals(records: list[dict]) -> None:
    verdict = lambda ok: "met" if ok else "NOT met"
    first = records[0]
    if first["scale"] == 1:
        bf16, share = first["harness_bf16_s"], first["harness_bf16_s"] / first["harness_fp32_s"]
        print(f"scale 1: bf16 {bf16:.4f} s/epoch (goal <= {TARGET_BF16_S}: {verdict(bf16 <= TARGET_BF16_S)}), "
              f"bf16/fp32 {share:.2f} (goal <= {TARGET_BF16_SHARE:.2f}: {verdict(share <= TARGET_BF16_SHARE)})")
    for r in records[1:]:
        limit = TARGET_GROWTH_PER_SCALE * r["scale"] / first["scale"]
        growth = {p: r[f"harness_{p}_s"] / first[f"harness_{p}_s"] for p in ("fp32", "bf16")}
        rss = r["harness_peak_rss_mb"]
        print(f"scale {r['scale']} vs {first['scale']}: epoch x{growth['fp32']:.1f} fp32, x{growth['bf16']:.1f} bf16 "
              f"(goal <= {limit:.0f}x: fp32 {verdict(growth['fp32'] <= limit)}, bf16 {verdict(growth['bf16'] <= limit)}); "
              f"harness peak RSS {rss:,.0f} MB (goal <= {TARGET_RSS_MB}: {verdict(rss is not None and rss <= TARGET_RSS_MB)})")


def main(argv: Sequence[str] | None = None) -> list[dict]:
    """Run the benchmark at each scale, print the tables and the goals, return (and with --json write) the records."""
    args = parse_args(argv)
    keep_freed_memory()  # as every cg.run job
    records = []
    for scale in args.scale:
        records.append(run_scale(args, scale))
        print_scale(records[-1])
    print_goals(records)
    if args.json:
        args.json.write_text(json.dumps(records, indent=1) + "\n")
    bad = [(r["scale"], n, d) for r in records for n, d in r["max_diff_vs_pyg"].items() if d > MAX_OUTPUT_DIFF]
    bad += [(r["scale"], "bf16 vs fp32", r["bf16_rel_diff"]) for r in records if r["bf16_rel_diff"] > MAX_BF16_REL_DIFF]
    if bad:
        raise SystemExit(f"outputs disagree beyond their limits (pyg {MAX_OUTPUT_DIFF}, bf16 {MAX_BF16_REL_DIFF}): {bad}")
    return records


if __name__ == "__main__":
    main()
