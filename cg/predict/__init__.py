"""``python -m cg.predict``: rank the rooms for an object given by image or by name (see ``__main__``); the
work lives in :mod:`cg.predict.predictor`."""

BUNDLE = "predictor.pt"  # the artifact every trained run logs (cg.train.artifacts.predictor_bundle)
