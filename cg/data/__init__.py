"""Verified access to the CLIPGraphs / Housekeep data files.

Files are listed in the shipped ``manifest.tsv``, fetched into a cache
(``CG_DATA_DIR``, default ``~/.cache/cg/data``) from ``CG_DATA_SOURCE`` (a
directory or base URL) or their pinned URLs, and verified before use. Fetch all
with ``python -m cg.data fetch``; the loaders below also fetch on first use.
"""
from cg.data.errors import DataError
from cg.data.fetch import fetch, require, verify
from cg.data.gpt import GptPredictions, gpt3_predictions, parse_gpt_rankings
from cg.data.housekeep import (
    SCORE_NAMES,
    HousekeepAnnotations,
    HousekeepScores,
    housekeep_annotations,
    housekeep_scores,
    housekeep_split,
)
from cg.data.loaders import (
    EMBEDDING_NAMES,
    feature_file,
    ground_truth,
    ground_truth_matrix,
    image_keys,
    object_categories,
    objects,
    released_checkpoint,
    rooms,
    text_embeddings,
)
from cg.data.manifest import ManifestEntry, git_blob_sha1, load_manifest
from cg.data.safe_pickle import load_pickled_npy

__all__ = [
    "EMBEDDING_NAMES", "SCORE_NAMES", "DataError", "GptPredictions", "HousekeepAnnotations", "HousekeepScores",
    "ManifestEntry", "feature_file", "fetch", "git_blob_sha1", "gpt3_predictions", "ground_truth",
    "ground_truth_matrix", "housekeep_annotations", "housekeep_scores", "housekeep_split", "image_keys",
    "load_manifest", "load_pickled_npy", "object_categories", "objects", "parse_gpt_rankings", "released_checkpoint",
    "require", "rooms", "text_embeddings", "verify",
]
