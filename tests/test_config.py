"""Every option of every config group composes, and the objects it names can be built."""
import functools
from pathlib import Path

import pytest
import torch
from hydra.errors import ConfigCompositionException
from hydra.utils import instantiate
from omegaconf import OmegaConf

from cg.config import validate
from cg.graph.build import edge_spec
from cg.train.loop import loss_function
from tests.conftest import CONF, compose_config

GROUPS = ["method", "encoder", "arch", "features", "protocol", "edges", "model", "loss", "sampling", "inference"]
OPTIONS = [(g, p.stem) for g in GROUPS for p in sorted((CONF / g).glob("*.yaml"))]


@pytest.mark.parametrize("group, option", OPTIONS, ids=[f"{g}={o}" for g, o in OPTIONS])
def test_every_option_composes(group, option, tmp_path):
    cfg = compose_config([f"{group}={option}"], tmp_path)
    OmegaConf.to_container(cfg, resolve=True)  # every interpolation resolves
    assert cfg.method.runner._target_
    if group == "model":
        instantiate(cfg.model.net)
    if group == "loss":
        _check_loss_function(cfg.loss)
    if group == "edges":
        edge_spec(cfg.edges)
    if group == "encoder":
        assert callable(instantiate(cfg.encoder.source))


def _check_loss_function(cfg):
    """``loss_function`` is a plain partial of the config's function, equal to Hydra's own partial."""
    plain, hydras = loss_function(cfg), instantiate(cfg.fn)
    assert type(plain) is functools.partial and plain.func is hydras.func
    generator = torch.Generator().manual_seed(0)
    anchor, positive = torch.randn(2, 4, 8, generator=generator)
    negatives, weight = torch.randn(4, 3, 8, generator=generator), torch.rand(4, generator=generator)
    assert torch.equal(plain(anchor, positive, negatives, weight), hydras(anchor, positive, negatives, weight))


def test_a_bad_option_is_hydras_error(tmp_path):
    with pytest.raises(ConfigCompositionException, match="loss"):
        compose_config(["loss=no_such_loss"], tmp_path)


def test_a_misspelt_key_is_hydras_error(tmp_path):
    with pytest.raises(ConfigCompositionException, match="weigth"):
        compose_config(["edges.spec.same_room.weigth=2"], tmp_path)


@pytest.mark.parametrize("override, message", [
    ("sampling.k=abc", "sampling.k"),
    ("loss.temperature=warm", "temperature"),
    ("edges.spec.same_room.mode=3", None),
])
def test_a_wrong_type_fails_at_composition(override, message, tmp_path):
    if message is None:  # a value of the right type but not one of the modes fails in the dataclass check
        cfg = compose_config([override], tmp_path)
        with pytest.raises(ValueError, match="mode"):
            edge_spec(cfg.edges)
        return
    with pytest.raises(ConfigCompositionException, match=message):
        compose_config([override], tmp_path)


@pytest.mark.parametrize("override, message", [
    ("sampling.k=0", "sampling.k=0: expected a value > 0"),
    ("loss.temperature=-1", "loss.temperature=-1.0"),
    ("train.epochs=0", "train.epochs"),
    ("edges.negative_weights=flip", "edges.negative_weights"),
    ("sampling=hard_negative sampling.pool=3", "sampling.pool=3"),
    ("train.precision=fp16", "train.precision='fp16': expected one of"),
])
def test_out_of_range_values_are_named(override, message, tmp_path):
    cfg = compose_config(override.split(), tmp_path)
    with pytest.raises(ValueError, match=message.replace(".", r"\.")):
        validate(cfg)
