"""fit's selection rules with a scripted validation score: which epochs validate, when patience stops the run,
and that the model ends with the weights of its best validation (the first of equal scores, epoch 0 included);
what one training step, a refit without validation and the sampler's check do."""
import copy

import pytest
import torch
from omegaconf import OmegaConf

from cg.graph.build import build_graph
from cg.loss import clipgraphs_loss
from cg.model.encoders import GCNEncoder
from cg.sampling import RoomAnchorSampler
from cg.errors import ConfigError
from cg.train.loop import check_sampler, fit, train_for, train_step
from tests.conftest import compose_config
from tests.train.test_learning import toy


class Script:
    """A validate callback that returns the next scripted score and remembers the weights it was shown."""

    def __init__(self, scores):
        self.scores, self.states = list(scores), []

    def __call__(self, model) -> float:
        self.states.append(copy.deepcopy(model.state_dict()))
        return self.scores[len(self.states) - 1]


@pytest.fixture(scope="module")
def parts(tmp_path_factory):
    x, object_room, rooms = toy(n_rooms=3, per_room=6, dim=8)
    n = len(object_room)
    cfg = compose_config([], tmp_path_factory.mktemp("loop"))
    graph = build_graph(x, torch.arange(n), object_room, rooms, torch.full((n, 3), 0.5).numpy(),
                        torch.full((n, 3), 0.2).numpy(), cfg.edges, torch.Generator().manual_seed(0))
    return graph


def stepper(graph, dropout: float = 0.0):
    """A fresh seeded network, its sampler over ``graph``, the paper's loss and Adam: what a run trains with."""
    torch.manual_seed(0)
    model = GCNEncoder(8, [16], 8, dropout=dropout, negative_slope=0.2)
    sampler = RoomAnchorSampler(graph.room_nodes, torch.arange(len(graph.node_object)), graph.node_room,
                                graph.pos_weight, k=4, batch_size=8)
    return model, sampler, lambda *a: clipgraphs_loss(*a, temperature=0.1), torch.optim.Adam(model.parameters(), lr=0.05)


def fit_scripted(graph, scores, **train):
    model, sampler, loss, optimizer = stepper(graph)
    start = copy.deepcopy(model.state_dict())
    cfg = OmegaConf.create({"epochs": 6, "eval_every": 1, "patience": 100, "progress": False, "precision": "fp32", **train})
    script, logged = Script(scores), []
    result = fit(model, graph, sampler, loss, optimizer, cfg, script, lambda v, step: logged.append((step, v)),
                 torch.Generator().manual_seed(0))
    return model, start, script, result, logged


def same(a: dict, b: dict) -> bool:
    return set(a) == set(b) and all(torch.equal(a[k], b[k]) for k in a)


def test_the_model_ends_with_its_best_validation_weights_not_its_last(parts):
    model, _, script, result, logged = fit_scripted(parts, [0.2, 0.5, 0.9, 0.3, 0.9, 0.1, 0.4])
    assert (result.best_epoch, result.best_val, result.epochs_run) == (2, 0.9, 6)  # epoch 4's 0.9 is no gain
    assert same(model.state_dict(), script.states[2])
    assert not same(model.state_dict(), script.states[-1]) and not same(script.states[2], script.states[4])
    assert [step for step, _ in logged] == list(range(7))
    assert logged[0] == (0, {"val_mAP": 0.2}) and logged[3][1]["val_mAP"] == 0.3 and "train_loss" in logged[3][1]
    assert [h["epoch"] for h in result.history] == list(range(7))  # the untrained network's evaluation first


def test_the_untrained_network_is_kept_when_no_epoch_beats_it(parts):
    model, start, script, result, _ = fit_scripted(parts, [0.9, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    assert (result.best_epoch, result.best_val) == (0, 0.9)
    assert same(model.state_dict(), start) and same(script.states[0], start)


def test_patience_counts_evaluations_without_a_gain(parts):
    # gains at evaluations 1 and 3; two stale evaluations after epoch 3 stop the run at epoch 5
    _, _, script, result, logged = fit_scripted(parts, [0.5, 0.6, 0.6, 0.7, 0.1, 0.2, 0.9], epochs=20, patience=2)
    assert result.epochs_run == 5 and len(script.states) == 6 and result.best_epoch == 3
    assert logged[-1][0] == 5


def test_patience_counts_stale_evaluations_from_the_first_one(parts):
    _, _, _, result, _ = fit_scripted(parts, [0.5, 0.4, 0.9], epochs=20, patience=1)
    assert (result.epochs_run, result.best_epoch, result.best_val) == (1, 0, 0.5)
    _, _, _, result, _ = fit_scripted(parts, [0.5, 0.4, 0.3, 0.9], epochs=20, patience=2)  # no gain from the start
    assert (result.epochs_run, result.best_epoch) == (2, 0)


def test_validation_every_k_epochs_and_at_the_last(parts):
    _, _, script, result, logged = fit_scripted(parts, [0.1, 0.2, 0.3, 0.4], epochs=7, eval_every=3)
    validated = [step for step, values in logged if "val_mAP" in values]
    assert validated == [0, 3, 6, 7] and len(script.states) == 4
    assert [h["epoch"] for h in result.history if "val_mAP" in h] == [0, 3, 6, 7]
    assert result.best_epoch == 7 and result.epochs_run == 7


def test_a_non_finite_loss_stops_training_with_advice(parts):
    model, sampler, _, optimizer = stepper(parts)
    nan_loss = lambda *a: (a[0] * float("nan")).sum()
    with pytest.raises(FloatingPointError, match="loss.temperature"):
        train_step(model, parts, sampler, nan_loss, optimizer, torch.Generator().manual_seed(0))


def test_a_step_trains_in_training_mode_on_its_own_gradients(parts):
    model, sampler, loss, optimizer = stepper(parts, dropout=0.5)  # with dropout, the mode matters
    model.eval()  # as a validation leaves it
    modes = []
    model.register_forward_pre_hook(lambda module, args: modes.append(module.training))
    for parameter in model.parameters():
        parameter.grad = torch.full_like(parameter, float("nan"))  # a gradient left from before the step
    train_step(model, parts, sampler, loss, optimizer, torch.Generator().manual_seed(0))
    assert modes == [True]
    assert all(bool(torch.isfinite(parameter).all()) for parameter in model.parameters())


def test_a_refit_takes_exactly_its_epochs_steps(parts):
    model, sampler, loss, optimizer = stepper(parts)
    start, logged = copy.deepcopy(model.state_dict()), []
    train_for(model, parts, sampler, loss, optimizer, 3, lambda values, step: logged.append((step, list(values))),
              torch.Generator().manual_seed(0))
    assert logged == [(1, ["train_loss"]), (2, ["train_loss"]), (3, ["train_loss"])]
    assert not same(model.state_dict(), start)


def test_the_sampler_check_refuses_more_negatives_than_the_graph_has(tmp_path):
    node_room = torch.arange(3).repeat_interleave(6)  # 3 rooms: an object has 2 other rooms
    check_sampler(compose_config(["sampling=object_anchor", "sampling.k=2"], tmp_path).sampling, node_room, 3)
    with pytest.raises(ConfigError, match="sampling.k=3: expected at most 2 negative rooms"):
        check_sampler(compose_config(["sampling=object_anchor", "sampling.k=3"], tmp_path).sampling, node_room, 3)
