"""``python -m cg.predict``: rank the 17 rooms for an object given by image or by name.

    python -m cg.predict --run RUN_ID --image photo.jpg
    python -m cg.predict --checkpoint predictor.pt --text whisk --json
    python -m cg.predict --run RUN_ID --image photo.jpg --weights /models/ViT-H-14.pt   # or arch.weights=PATH

A name among the run's objects is answered from the text embedding the run was trained with (no CLIP model is
loaded). Any other name, and every image, is encoded with the run's CLIP backbone (``arch``: its hub tag or
weights file, as in extraction; ``--weights PATH`` or ``arch.*``/``extract.*`` overrides change it), passed
through the trained network alone (self edges only, as in the paper's inference) and scored by cosine
similarity against the room embeddings saved with the run.
"""
from __future__ import annotations

import json
import os

from cg.errors import CommandLine, reported
from cg.predict import BUNDLE


def main(argv: list[str] | None = None) -> None:
    parser = CommandLine(prog="python -m cg.predict", description=__doc__.splitlines()[0])
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--run", help="MLflow run id of a trained run")
    source.add_argument("--checkpoint", help=f"a {BUNDLE} file (an artifact of every trained run)")
    query = parser.add_mutually_exclusive_group(required=True)
    query.add_argument("--image", help="an image file of the object")
    query.add_argument("--text", help="the object's name")
    parser.add_argument("--weights", help="a local open_clip state dict for the run's backbone (arch.weights)")
    parser.add_argument("overrides", nargs="*", help="arch.KEY=VALUE / extract.KEY=VALUE for the query's encoder")
    parser.add_argument("--json", action="store_true", help="print a JSON list of {room, score}")
    parser.add_argument("--tracking-uri", default=os.environ.get("MLFLOW_TRACKING_URI", "sqlite:///mlflow.db"))
    args = parser.parse_intermixed_args(argv)
    os.environ.setdefault("MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR", "false")  # one bundle: a bar is noise
    # imported after the arguments: the predictor loads torch and the encoders (~2 s), which --help and a bad
    # argument do not need
    from cg.predict.predictor import predict

    with reported():
        ranked = predict(args)
    if args.json:
        print(json.dumps(ranked))
    else:
        for place, row in enumerate(ranked, 1):
            print(f"{place:2d}. {row['room']:<16} {row['score']:+.4f}")


if __name__ == "__main__":
    main()
