"""``python -m cg.predict``: rank the 17 rooms for an object given by image or by name.

    python -m cg.predict --run RUN_ID --image photo.jpg
    python -m cg.predict --checkpoint predictor.pt --text whisk --json

The query is encoded with the run's CLIP backbone (``arch``: tag or weights file, as in extraction),
passed through the trained network alone (self edges only, as in the paper's inference), and scored
by cosine similarity against the room embeddings saved with the run.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import torch
from hydra.utils import instantiate
from omegaconf import OmegaConf

from cg.evaluate.scores import cosine_scores
from cg.features.errors import FeatureError
from cg.train.inference import embed_alone


def load_bundle(run_id: str | None, checkpoint: str | None, tracking_uri: str) -> dict:
    """The predictor bundle of an MLflow run (downloaded) or a local file; weights-only loading."""
    if run_id:
        import mlflow

        mlflow.set_tracking_uri(tracking_uri)
        checkpoint = mlflow.artifacts.download_artifacts(run_id=run_id, artifact_path="predictor.pt")
    return torch.load(checkpoint, map_location="cpu", weights_only=True)


def encode_query(cfg, image: str | None, text: str | None) -> torch.Tensor:
    """The query's CLIP features ``(1, d)``, encoded like the features the run was trained on."""
    from cg.features.encoders import load_encoder
    from cg.features.extract import encoder_spec
    from cg.features.images import decode_rgb

    encoder = load_encoder(encoder_spec(cfg))
    if text is not None:
        return encoder.encode_texts([text], list(cfg.extract.object_templates), batch_size=len(cfg.extract.object_templates))
    picture = decode_rgb(Path(image).read_bytes(), cfg.extract.max_pixels)
    return encoder.encode_images(encoder.preprocess(picture)[None])


def rank_rooms(bundle: dict, query: torch.Tensor) -> list[dict]:
    """``[{"room": ..., "score": ...}]`` for every room, best first."""
    model = instantiate(bundle["net"])
    model.load_state_dict(bundle["state_dict"])
    scores = cosine_scores(embed_alone(model, query), bundle["rooms"])[0]
    order = torch.argsort(scores, descending=True, stable=True)
    return [{"room": bundle["room_names"][i], "score": round(float(scores[i]), 6)} for i in order.tolist()]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m cg.predict", description=__doc__.splitlines()[0])
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--run", help="MLflow run id of a trained run")
    source.add_argument("--checkpoint", help="a predictor.pt file (an artifact of every trained run)")
    query = parser.add_mutually_exclusive_group(required=True)
    query.add_argument("--image", help="an image file of the object")
    query.add_argument("--text", help="the object's name")
    parser.add_argument("--json", action="store_true", help="print a JSON list of {room, score}")
    parser.add_argument("--tracking-uri", default=os.environ.get("MLFLOW_TRACKING_URI", "sqlite:///mlflow.db"))
    args = parser.parse_args(argv)
    try:
        bundle = load_bundle(args.run, args.checkpoint, args.tracking_uri)
        ranked = rank_rooms(bundle, encode_query(OmegaConf.create(bundle["config"]), args.image, args.text))
    except (FeatureError, OSError) as err:
        print(f"error: {err}", file=sys.stderr)
        raise SystemExit(2) from err
    if args.json:
        print(json.dumps(ranked))
    else:
        for place, row in enumerate(ranked, 1):
            print(f"{place:2d}. {row['room']:<16} {row['score']:+.4f}")


if __name__ == "__main__":
    main()
