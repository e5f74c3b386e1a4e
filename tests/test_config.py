"""Every option of every config group composes, and the objects it names can be built."""
import functools
import re

import pytest
import torch
from hydra.errors import ConfigCompositionException
from hydra.utils import instantiate
from omegaconf import OmegaConf

from cg.config import ConfigError
from cg.config.schemas import Config
from cg.config.validation import validate
from cg.graph.build import edge_spec
from cg.train.loop import loss_function
from tests.conftest import CONF, compose_config

GROUPS = ["method", "encoder", "arch", "features", "protocol", "selection", "labels", "edges", "model", "loss",
          "sampling", "inference", "train", "evaluate", "extract", "paths", "tracking"]
OPTIONS = [(g, p.stem) for g in GROUPS for p in sorted((CONF / g).glob("*.yaml"))]
ONLY_WITH = {"arch=ensemble_mean": ["method=prototypes"], "labels=housekeep_soft": ["method=prototypes"],
             "labels=mixed": ["method=prototypes"]}


@pytest.mark.parametrize("group, option", OPTIONS, ids=[f"{g}={o}" for g, o in OPTIONS])
def test_every_option_composes(group, option, tmp_path):
    cfg = compose_config([f"{group}={option}", *ONLY_WITH.get(f"{group}={option}", [])], tmp_path)
    checked = validate(cfg)  # every interpolation resolves and every value fits its group's schema
    assert getattr(checked, group) == OmegaConf.to_object(OmegaConf.merge(
        OmegaConf.structured(type(getattr(checked, group))), OmegaConf.to_container(cfg[group], resolve=True)))
    assert cfg.hydra.runtime.choices[group] == option  # the option asked for is the one composed
    if group == "model":
        instantiate(cfg.model.net)
    if group == "loss":
        _check_loss_function(cfg.loss)
    if group == "edges":
        edge_spec(cfg.edges)
    if group == "encoder":
        assert callable(instantiate(cfg.encoder.source))


def test_a_check_leaves_nothing_behind_for_the_next(tmp_path):
    """The schema is built once per process: a config's keys and values must not reach the next config's check."""
    gat = validate(compose_config(["model=gat", "train.lr=0.5"], tmp_path))
    cfg = compose_config(["model=gcn"], tmp_path)
    plain = OmegaConf.to_container(OmegaConf.masked_copy(cfg, [k for k in cfg if k != "hydra"]), resolve=True)
    gcn = validate(cfg)
    assert "heads" in gat.model.net and gat.train.lr == 0.5
    assert gcn == OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(Config), plain))
    assert "heads" not in gcn.model.net and gcn.train.lr != 0.5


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
    ("sampling.k=abc", "sampling.k='abc': expected an integer"),
    ("loss.temperature=warm", "loss.temperature='warm': expected a number"),
    ("train.deterministic=maybe", "train.deterministic='maybe': expected true or false"),
    ("arch.pretrained=[1]", "arch.pretrained=[1]: expected a string or null"),
    ("+sampling.kk=3", "sampling.kk: not a key of this config group"),
    ("edges.spec.same_room.mode=3", "edges.spec.same_room.mode='3': expected one of uniform_random, constant"),
])
def test_a_wrong_type_or_key_is_named_before_anything_runs(override, message, tmp_path):
    cfg = compose_config([override], tmp_path)  # composes: option files carry no schema of their own
    with pytest.raises(ConfigError, match=re.escape(message)):
        validate(cfg)


def test_an_output_folder_under_a_file_is_named(tmp_path):
    (tmp_path / "a-file").write_text("")
    cfg = compose_config([f"paths.output_dir={tmp_path / 'a-file' / 'out'}"], tmp_path)
    with pytest.raises(ConfigError, match=re.escape(f"paths.output_dir='{tmp_path / 'a-file' / 'out'}': expected a "
                                                    f"folder, or one that can be made ({tmp_path / 'a-file'} is a file)")):
        validate(cfg)


@pytest.mark.parametrize("override, message", [
    ("sampling.k=0", "sampling.k=0: expected a finite value > 0"),
    ("loss.temperature=-1", "loss.temperature=-1.0"),
    ("train.epochs=0", "train.epochs"),
    ("edges.negative_weights=flip", "edges.negative_weights"),
    ("sampling=hard_negative sampling.pool=3", "sampling.pool=3"),
    ("train.lr=inf", "train.lr=inf: expected a finite number"),
    ("train.lr=nan", "train.lr=nan: expected a finite number"),
    ("loss.margin=-inf", "loss.margin=-inf: expected a finite number"),
    ("evaluate.ties=bogus", "evaluate.ties='bogus': expected one of expected, pessimistic, optimistic, index"),
    ("model.init=bogus", "model.init='bogus': expected one of null, released"),
    ("inference.query=image", "inference.query='image': expected one of nodes, text"),
    ("images=/nonexistent/irona", "images='/nonexistent/irona': expected an existing image folder"),
    ("arch.weights=/nonexistent.pt", "arch.weights='/nonexistent.pt': expected an existing weights file"),
    ("protocol.split.folds=2", "protocol.split.folds=2: expected an integer >= 3"),
    ("protocol.split.folds=5 protocol.split.fold=5", "protocol.split.fold=5: expected 0 <= fold < folds=5"),
    ("seed=-1", "seed=-1: expected an integer >= 0"),
    ("tracking.experiment=''", "tracking.experiment='': expected an experiment name"),
    ("selection=cv selection.folds=1", "selection.folds=1: expected >= 2"),
    ("method=prototypes labels=mixed labels.housekeep_weight=1.5", "labels.housekeep_weight=1.5: expected a fraction"),
    ("method=prototypes method.search.pull=[]", "method.search.pull"),
    ("method=cache method.search.beta=[fast]", "method.search.beta"),
    ("labels=housekeep_soft", "labels=housekeep_soft and labels=mixed give soft room scores"),
    ("labels=mixed", "labels=housekeep_soft and labels=mixed give soft room scores"),
    ("arch=ensemble_mean", "arch=ensemble_mean averages per-backbone fits"),
    ("method=prototypes arch=ensemble_mean arch.combine=median", "arch.combine='median'"),
    ("method=wise method.adapter.steps=-1", "method.adapter.steps=-1: expected an integer >= 0"),
    ("method=prototypes method.adapter.lr=0", "method.adapter.lr=0: expected a number > 0"),
    ("method=prototypes labels=housekeep_top labels.min_agreement=2", "labels.min_agreement=2"),
    ("train.precision=fp16", "train.precision='fp16': expected one of"),
    ("protocol.split.seed=abc", "protocol.split.seed='abc': expected an integer >= 0"),
    ("protocol=seen protocol.split.seed=-2", "protocol.split.seed=-2: expected an integer >= 0"),
    ("protocol=seen protocol.split.use_released_split=maybe", "protocol.split.use_released_split='maybe'"),
    ("protocol.split.fold=3", "protocol.split.fold=3: needs protocol.split.folds"),  # not Housekeep's split in silence
    ("method=prototypes method.search.temperature=[0.05,0]", "method.search.temperature=0: expected values > 0"),
    ("method=prototypes method.search.pull=-0.1", "method.search.pull=-0.1: expected values >= 0"),
    ("method=wise method.search.alpha=[-0.5,1]", "method.search.alpha=-0.5: expected values >= 0"),
    ("method=cache method.search.beta=[1,-1]", "method.search.beta=-1: expected values >= 0"),
    ("method=cache ~method.search.beta", "method.search must set exactly ['alpha', 'beta', 'temperature'] (missing ['beta']"),
    ("method=wise +method.search.pull=1", "(missing [], unknown ['pull'])"),
    ("edges.spec.same_room.low=0.9 edges.spec.same_room.high=0.1",
     "edges.spec.same_room.low=0.9: expected <= edges.spec.same_room.high=0.1"),
    ("model.net.dropout=1.0", "model.net.dropout=1.0: expected a probability in [0, 1)"),
    ("model=mlp model.net.hidden=[256,0]", "model.net.hidden=[256, 0], out_dim=128: expected widths >= 1"),
    ("model.net.out_dim=-2", "out_dim=-2: expected widths >= 1"),
    ("model=gat model.net.heads=0", "model.net.heads=0: expected an integer >= 1"),
    ("model=propagation model.net.hops=0", "model.net.hops=0: expected an integer >= 1"),
    ("model=room_nodes model.net.hops=1.5", "model.net.hops=1.5: expected an integer >= 1"),
    ("model.net.negative_slope=abc", "model.net.negative_slope='abc': expected a number"),
    ("model=mlp model.net.dropout=high", "model.net.dropout='high': expected a probability in [0, 1)"),
    ("+model.net.residual=true", "model.net.residual=true needs out_dim == in_dim, got 128 != 1024"),
    ("model.net.in_dim=512", "model.net.in_dim=512: expected arch.dim=1024, the features' width"),
    ("model=sage +model.net.bogus=1", "model.net: _Stack.__init__() got an unexpected keyword argument 'bogus'"),
])
def test_out_of_range_values_are_named(override, message, tmp_path):
    cfg = compose_config(override.split(), tmp_path)
    with pytest.raises(ConfigError, match=re.escape(message)):
        validate(cfg)


@pytest.mark.parametrize("override", [
    "method=wise method.adapter.steps=0",  # the minimum itself: no tuning, the zero-shot start
    "protocol.split.folds=3 protocol.split.fold=2",
    "selection=cv selection.folds=2",
    "seed=0",
    "protocol.split.seed=0 protocol.split.fold=0",
    "method=prototypes method.search.pull=0",
    "method=wise method.search.alpha=0",
    "method=cache method.search.alpha=0 method.search.beta=0",
    "model.net.dropout=0 model.net.hidden=[1] model.net.out_dim=1",
    "model=gat model.net.heads=1",
])
def test_a_value_at_its_minimum_is_accepted(override, tmp_path):
    validate(compose_config(override.split(), tmp_path))


@pytest.mark.parametrize("method", ["baseline", "zero_shot", "prototypes"])
@pytest.mark.parametrize("override, message", [
    ("model=sage +model.net.bogus=1", "unexpected keyword argument 'bogus'"),
    ("model.net.in_dim=512", "model.net.in_dim=512: expected arch.dim=1024"),
])
def test_a_network_the_method_does_not_train_is_not_built(method, override, message, tmp_path):
    """A method builds only the groups it reads (``method.groups``): a baseline, zero-shot or an adapter trains
    no network, so a network its run never makes refuses nothing (nor costs the meta build's ~0.5 s of
    imports); the same value refuses a graph's run."""
    validate(compose_config([f"method={method}", *override.split()], tmp_path))
    with pytest.raises(ConfigError, match=re.escape(message)):
        validate(compose_config(["method=clipgraphs", *override.split()], tmp_path))


def test_a_split_the_method_does_not_read_is_not_built(tmp_path):
    """A baseline's scores are fixed per object, whatever the split; the split's own refusal is a graph's."""
    validate(compose_config(["method=baseline", "protocol.split.fold=3"], tmp_path))
    with pytest.raises(ConfigError, match="needs protocol.split.folds"):
        validate(compose_config(["method=zero_shot", "protocol.split.fold=3"], tmp_path))


def test_debug_fast_is_short_and_logs_to_a_scratch_store_of_its_own(tmp_path):
    cfg = compose_config(["debug=fast"], tmp_path, quick=False)
    validate(cfg)
    assert (cfg.train.epochs, cfg.train.tsne, cfg.train.progress) == (5, False, False)
    assert cfg.tracking.experiment == "debug"  # never "clipgraphs", the experiment every report reads
    assert cfg.tracking.uri == f"sqlite:///{cfg.paths.output_dir}/debug/mlflow.db"
    assert cfg.hydra.runtime.choices["debug"] == "fast"
