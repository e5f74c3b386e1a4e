"""The one short check to run where a GPU is lent: the harness's training epoch on it at scales 1 and 10
(float32 and bfloat16) and open_clip's image throughput for the three backbones (random init), in one
JSON.

    python benchmarks/gpu_check.py --json $OUT/gpu.json                    # on the GPU machine
    python benchmarks/gpu_check.py --device cpu --smoke --json check.json  # the same code, tiny, here

The epoch is the harness's own (``cg.train.loop.train_step`` on a ``benchmarks/gcn_epoch.py`` graph moved
with ``KnowledgeGraph.to``; the sampler draws on the CPU, as in every run), timed as ``gcn_epoch.py`` times
it (each step ends in ``loss.item()``, so a CUDA step is timed to its end). Before the timing, the
network's eval-mode output on the device is compared with the CPU's at the same weights
(``max_rel_diff_vs_cpu``: the CPU's GEMMs and the GPU's round differently, within ~1e-5 of the largest
output in float32). Images: batches of random preprocessed-size tensors through
``ClipEncoder.encode_images`` at the encoder's precision (``auto``: fp16 on a GPU); decoding and resizing,
CPU work, are not in it. A measurement that fails is recorded with its error and the rest still run, so
one run says what works on the device; the exit code is 1 when any failed.
"""
from __future__ import annotations

import argparse
import copy
import json
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import cg  # noqa: F401  (first: it quiets torch_geometric's import-time warning, which gcn_epoch imports)
import torch
from hydra.utils import instantiate

import gcn_epoch
from cg.features.encoders import EncoderSpec, load_encoder

BACKBONES = ("ViT-H-14", "RN50", "convnext_base")  # conf/arch/{vit,rn50,convnext}.yaml's open_clip models


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cuda", help="torch device (default cuda)")
    parser.add_argument("--scale", type=int, nargs="+", default=[1, 10], help="images per object = 15 x S")
    parser.add_argument("--epochs", type=int, default=30, help="timed epochs per precision")
    parser.add_argument("--warmup", type=int, default=5, help="untimed epochs before them")
    parser.add_argument("--models", nargs="+", default=list(BACKBONES), help="open_clip model names")
    parser.add_argument("--image-size", type=int, default=None, help="input resolution (default: the model's)")
    parser.add_argument("--batch", type=int, default=64, help="images per batch")
    parser.add_argument("--batches", type=int, default=10, help="timed batches per model (after 2 untimed)")
    parser.add_argument("--json", type=Path, default=None, help="write the record here")
    parser.add_argument("--smoke", action="store_true", help="tiny graph and few batches (the models stay as given)")
    args = parser.parse_args(argv)
    args.graph = gcn_epoch.parse_args(["--smoke"] if args.smoke else [])
    if args.smoke:
        args.epochs, args.warmup, args.batch, args.batches = 2, 1, 2, 1
    return args


def attempt(measure: Callable[[], dict], **known) -> dict:
    """``measure()``'s record, or what is known of it with the error that stopped it."""
    try:
        return {**known, **measure()}
    except Exception as error:  # noqa: BLE001 - the record says what failed; the other checks still run
        return {**known, "error": f"{type(error).__name__}: {str(error).strip().splitlines()[0][:300]}"}


def epoch_record(args: argparse.Namespace, scale: int) -> dict:
    """One scale: the output check against the CPU, then s/epoch in each precision and the peak GPU memory."""
    g = args.graph
    overrides = ["sampling.k=2"] if args.smoke else []
    graph, cfg = gcn_epoch.generate(g.objects, g.images_per_object * scale, g.rooms, g.dim, g.seed, overrides)
    model = instantiate(cfg.model.net)
    state = copy.deepcopy(model.state_dict())
    on_cpu = gcn_epoch.output_of(model, graph, state)
    graph, device = graph.to(args.device), torch.device(args.device)
    model.to(device)
    on_device = gcn_epoch.output_of(model, graph, state).cpu()
    record = {"nodes": graph.data.num_nodes, "edges": graph.counts["edges_total"],
              "max_rel_diff_vs_cpu": ((on_device - on_cpu).abs().max() / on_cpu.abs().max()).item()}
    for precision in ("fp32", "bf16"):
        model.load_state_dict(state)
        _reset_peak(device)
        timing = gcn_epoch.time_epochs(model, graph, cfg, args.epochs, args.warmup, precision)
        record[f"harness_{precision}_s"] = timing["epoch_s"]
        record[f"harness_{precision}_median_s"] = timing["median_s"]
        record[f"peak_device_mb_{precision}"] = _peak_mb(device)
    return record


def images_record(args: argparse.Namespace, name: str) -> dict:
    """Images per second through the random-init ``name`` at its preprocessed input size."""
    encoder = load_encoder(EncoderSpec(model=name, image_size=args.image_size, device=args.device))
    size = encoder.model.visual.image_size
    height, width = (size, size) if isinstance(size, int) else size
    batch = torch.randn(args.batch, 3, height, width, generator=torch.Generator().manual_seed(0))
    for _ in range(2):  # kernel selection and allocator growth
        encoder.encode_images(batch)
    start = time.perf_counter()
    for _ in range(args.batches):
        encoder.encode_images(batch)  # returns CPU tensors: each batch is timed to its end
    seconds = time.perf_counter() - start
    return {"image_size": [height, width], "precision": encoder.precision, "batch": args.batch,
            "parameters_m": sum(p.numel() for p in encoder.model.visual.parameters()) / 1e6,
            "images_per_s": args.batch * args.batches / seconds}


def _reset_peak(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.reset_peak_memory_stats(device)


def _peak_mb(device: torch.device) -> float | None:
    return torch.cuda.max_memory_allocated(device) / 2**20 if device.type == "cuda" else None


def describe(device: str) -> dict:
    name = torch.cuda.get_device_name(device) if device.startswith("cuda") else "cpu"
    return {"device": device, "name": name, "torch": torch.__version__, "cuda": torch.version.cuda}


def print_record(record: dict) -> None:
    print(f"{record['device']['name']} (torch {record['device']['torch']}, CUDA {record['device']['cuda']})")
    for r in record["epochs"]:
        numbers = " ".join(f"{k}={v:.4g}" for k, v in r.items() if isinstance(v, float))
        print(f"epoch, scale {r['scale']}: {r.get('error') or numbers}")
    for r in record["images"]:
        said = r.get("error") or f"{r['images_per_s']:.1f} images/s ({r['precision']}, batch {r['batch']}, " \
                                 f"{r['image_size'][0]}x{r['image_size'][1]}, {r['parameters_m']:.0f} M parameters)"
        print(f"images, {r['model']}: {said}")


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    if args.device.startswith("cuda") and not torch.cuda.is_available():
        print(f"error: --device {args.device}: torch sees no CUDA device here (use --device cpu to try the code)",
              file=sys.stderr)
        return 2
    record = {"device": describe(args.device),
              "epochs": [attempt(lambda: epoch_record(args, s), scale=s) for s in args.scale],
              "images": [attempt(lambda: images_record(args, m), model=m) for m in args.models]}
    print_record(record)
    if args.json:
        args.json.write_text(json.dumps(record, indent=1) + "\n")
    return 1 if any("error" in r for r in [*record["epochs"], *record["images"]]) else 0


if __name__ == "__main__":
    sys.exit(main())
