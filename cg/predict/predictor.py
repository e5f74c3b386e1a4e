"""What ``python -m cg.predict`` does once its command line is read: a run's bundle fetched and checked, the
query encoded (or found among the run's objects), the rooms ranked."""
from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf

from cg.data.safe_pickle import load_tensors
from cg.errors import UserError
from cg.evaluate.scores import cosine_scores
from cg.model.registry import build_encoder
from cg.predict import BUNDLE
from cg.train.inference import embed_alone

_FIELDS = {"state_dict": dict, "net": dict, "rooms": torch.Tensor, "room_names": list, "config": str}


def download_bundle(run_id: str, tracking_uri: str, into: Path) -> Path:
    """The run's ``predictor.pt``, downloaded into ``into``; a missing store, run or bundle is a UserError."""
    import mlflow

    from cg.tracking.store import client_for, find_run, sqlite_path

    path = sqlite_path(tracking_uri)
    if path is not None and not path.is_file():  # MLflow would create an empty store and find nothing
        raise UserError(f"--tracking-uri {tracking_uri}: no such store ({path} does not exist)")
    client = client_for(tracking_uri)
    run = find_run(client, run_id, tracking_uri)
    if BUNDLE not in {item.path for item in client.list_artifacts(run_id)}:
        method = run.data.params.get("method", "?")
        raise UserError(f"--run {run_id}: the run (method={method}) has no {BUNDLE}; only trained runs save one")
    return Path(mlflow.artifacts.download_artifacts(run_id=run_id, artifact_path=BUNDLE, dst_path=str(into),
                                                    tracking_uri=tracking_uri))


def load_bundle(path: Path) -> dict:
    """A predictor bundle read as data (tensors and containers only) and checked field by field."""
    bundle = load_tensors(path)
    if not isinstance(bundle, dict):
        raise UserError(f"{path}: holds a {type(bundle).__name__}, expected a predictor bundle (a dict)")
    wrong = [f"{key} (expected {kind.__name__})" for key, kind in _FIELDS.items() if not isinstance(bundle.get(key), kind)]
    if wrong:
        raise UserError(f"{path}: not a predictor bundle: missing or wrong {', '.join(wrong)}")
    objects, text = bundle.get("objects"), bundle.get("object_text")
    if objects is not None and not (isinstance(text, torch.Tensor) and text.dim() == 2 and len(text) == len(objects)):
        raise UserError(f"{path}: not a predictor bundle: object_text must hold one row per name in objects")
    return bundle


def known_text(bundle: dict, text: str) -> torch.Tensor | None:
    """The stored ``(1, d)`` text embedding of a name among the run's objects, else None."""
    name = "_".join(text.lower().split())
    objects = bundle.get("objects") or []
    return bundle["object_text"][objects.index(name)][None].float() if name in objects else None


def encode_query(cfg: DictConfig, image: Path | None, text: str | None) -> torch.Tensor:
    """The query's CLIP features ``(1, d)``, encoded like the features the run was trained on."""
    from cg.features.encoders import load_encoder
    from cg.features.extract import encoder_spec
    from cg.features.images import UnreadableImage, decode_rgb

    if image is not None:  # read before the (slow) model load: a typo fails at once
        try:
            picture = decode_rgb(image.read_bytes(), cfg.extract.max_pixels)
        except (OSError, UnreadableImage) as error:
            raise UserError(f"--image {image}: {error}") from None
    encoder = load_encoder(encoder_spec(cfg))
    if text is not None:
        templates = list(cfg.extract.object_templates)
        return encoder.encode_texts([text], templates, batch_size=len(templates))
    return encoder.encode_images(encoder.preprocess(picture)[None])


def rank_rooms(bundle: dict, query: torch.Tensor, source: str) -> list[dict]:
    """``[{"room": ..., "score": ...}]`` for every room, best first."""
    model = build_encoder(bundle["net"], source)
    try:
        model.load_state_dict(bundle["state_dict"])
    except RuntimeError as error:
        raise UserError(f"{source}: the weights do not fit model.net ({str(error).splitlines()[0]})") from None
    scores = cosine_scores(embed_alone(model, query), bundle["rooms"])[0]
    order = torch.argsort(scores, descending=True, stable=True)
    return [{"room": bundle["room_names"][i], "score": round(float(scores[i]), 6)} for i in order.tolist()]


def run_config(bundle: dict, weights: str | None, overrides: list[str]) -> DictConfig:
    """The run's config with ``--weights`` and the ``arch.*``/``extract.*`` overrides applied."""
    changes = [*overrides, *([f"arch.weights={weights}"] if weights else [])]
    bad = [o for o in changes if "=" not in o or not o.split("=", 1)[0].startswith(("arch.", "extract."))]
    if bad:
        raise UserError(f"override {bad[0]!r}: expected arch.KEY=VALUE or extract.KEY=VALUE (the query's encoder)")
    return OmegaConf.merge(OmegaConf.create(bundle["config"]), OmegaConf.from_dotlist(changes))


def predict(args: argparse.Namespace) -> list[dict]:
    with tempfile.TemporaryDirectory(prefix="cg-predict-") as tmp:
        path = download_bundle(args.run, args.tracking_uri, Path(tmp)) if args.run else Path(args.checkpoint)
        source = f"run {args.run}" if args.run else str(path)
        bundle = load_bundle(path)
    if args.text is not None and not args.text.strip():
        raise UserError("--text '': expected the name of an object")
    query = known_text(bundle, args.text) if args.text is not None else None
    if query is None:
        cfg = run_config(bundle, args.weights, args.overrides)
        query = encode_query(cfg, Path(args.image) if args.image else None, args.text)
    return rank_rooms(bundle, query, source)
