"""Fixtures for cg.features: a tiny random-init open_clip model, minimal configs, small image trees."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Callable

import open_clip
import pytest
from omegaconf import DictConfig, OmegaConf

from cg.features.synth import synth_tree
from tests.cli import TINY_CLIP

CONF = Path(__file__).resolve().parents[2] / "conf"
TINY_MODEL = "cg-test-tiny"
OBJECTS = ["apple", "bowl", "towel"]


@pytest.fixture(scope="session")
def tiny_model(tmp_path_factory) -> str:
    """Register the tiny architecture with open_clip (its registry is process-wide) and return its name."""
    path = tmp_path_factory.mktemp("open_clip_configs") / f"{TINY_MODEL}.json"
    path.write_text(json.dumps(TINY_CLIP))
    open_clip.add_model_config(path)
    return TINY_MODEL


@pytest.fixture
def make_cfg(tmp_path, tiny_model) -> Callable[..., DictConfig]:
    """Build the extraction config (arch, extract, paths, seed, images) from the real YAML files plus overrides.

    By default the tiny model with random init, objects from the folders and two rooms; tiny=False
    keeps the arch file's model. Only the groups extraction reads are loaded, so other groups' state
    does not matter here (the CLI test composes the whole config.yaml).
    """
    def make(*overrides: str, arch: str = "vit", tiny: bool = True) -> DictConfig:
        base = OmegaConf.create({
            "seed": 0, "images": None, "paths": {"features_dir": str(tmp_path / "features")},
            "arch": OmegaConf.load(CONF / "arch" / f"{arch}.yaml"),
            "extract": OmegaConf.load(CONF / "extract" / "default.yaml"),
        })
        defaults = ["extract.objects=folders", "extract.rooms=[kitchen,childs_room]", "extract.batch_size=4",
                    "extract.workers=2", "extract.device=cpu", "arch.pretrained=null"]
        if tiny:
            defaults += [f"arch.model={tiny_model}", "arch.dim=32"]
        return OmegaConf.merge(base, OmegaConf.from_dotlist([*defaults, *overrides]))

    return make


@pytest.fixture
def image_tree(tmp_path) -> Path:
    """A synthetic IRONA-style tree: 3 objects x 3 images of 40 px."""
    root = tmp_path / "images"
    synth_tree(root, OBJECTS, images_per_object=3, seed=0, size=40)
    return root
