"""Verified access to the CLIPGraphs / Housekeep data files.

Files are listed in the shipped ``manifest.tsv``, fetched into a cache
(``CG_DATA_DIR``, default ``~/.cache/cg/data``) from ``CG_DATA_SOURCE`` (a
directory or base URL) or their pinned URLs, and verified before use. Fetch all
with ``python -m cg.data fetch``; the loaders below also fetch on first use.

The loaders' names are imported from their modules when first read: fetching and
verifying need no torch, the loaders do, so ``python -m cg.data`` answers without
the ~2 s of importing it.
"""
from __future__ import annotations

from cg.data.errors import DataError
from cg.data.fetch import fetch, require, verify  # eager: the module cg.data.fetch would shadow a lazy fetch
from cg.data.manifest import ManifestEntry, git_blob_sha1, load_manifest
from cg.exports import lazy_exports

_HOMES = {  # name: the module of cg.data that defines it (they import torch)
    "GptPredictions": "gpt", "gpt3_predictions": "gpt", "parse_gpt_rankings": "gpt",
    "SCORE_NAMES": "housekeep", "HousekeepAnnotations": "housekeep", "HousekeepScores": "housekeep",
    "housekeep_annotations": "housekeep", "housekeep_scores": "housekeep", "housekeep_split": "housekeep",
    "EMBEDDING_NAMES": "loaders", "feature_file": "loaders", "ground_truth": "loaders",
    "ground_truth_matrix": "loaders", "image_keys": "loaders", "object_categories": "loaders",
    "objects": "loaders", "released_checkpoint": "loaders", "rooms": "loaders", "text_embeddings": "loaders",
    "load_pickled_npy": "safe_pickle",
}

__all__ = sorted([*_HOMES, "DataError", "ManifestEntry", "fetch", "git_blob_sha1", "load_manifest", "require",
                  "verify"])

__getattr__, __dir__ = lazy_exports(__name__, _HOMES)
