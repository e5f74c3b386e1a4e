"""Table I, the GPT-3 row and Housekeep's matrices on the real data, through the public loaders."""
import re
from importlib import resources

import numpy as np
import pytest
import yaml

from cg.evaluate.baselines import GptRankingScores, HousekeepMatrixScores, TextEmbeddingScores, evaluate_table
from tests import reference

PAPER = yaml.safe_load(resources.files("cg.report").joinpath("paper.yaml").read_text())["table1"]


@pytest.mark.parametrize("encoder, embeddings", [
    ("vit", "clip_ViT-H_14"), ("rn50", "clip_RN50"), ("convnext", "clip_convnext_base"), ("roberta", "roberta"),
])
def test_table1_matches_the_paper(real_data, data_mirror, encoder, embeddings):
    result = evaluate_table(TextEmbeddingScores(embeddings)(), ties="expected")
    assert result.metrics["n_objects"] == 269 and result.notes == []
    exact = reference.text_zero_shot(data_mirror, embeddings, reference.objects(data_mirror))
    for metric, published in PAPER[encoder].items():
        assert result.metrics[metric] == pytest.approx(published, abs=0.005), metric
        assert result.metrics[metric] == pytest.approx(exact[metric], abs=1e-6), metric


def test_glove_map_matches_and_ties_are_reported(real_data, data_mirror):
    result = evaluate_table(TextEmbeddingScores("glove")(), ties="expected")
    assert result.metrics["mAP"] == pytest.approx(PAPER["glove"]["mAP"], abs=0.005)
    objects, _ = reference.embeddings(data_mirror, "glove")
    zero = int((np.abs(objects).sum(axis=1) == 0).sum())
    assert zero == 183 and result.notes == ["183 object embeddings are all zeros: their 17 rooms tie (see the tie policy)"]
    # the policies bracket each other: pessimistic <= expected <= optimistic
    for k in (1, 3, 5):
        assert result.metrics[f"hit{k}_pessimistic"] <= result.metrics[f"hit{k}"] <= result.metrics[f"hit{k}_optimistic"]


def gpt3_reference(mirror) -> dict[str, float]:
    """GPT-3's metrics from gpt_pred.txt by the documented repairs: each room at its first mention, rooms
    never mentioned after every mentioned one in rooms.txt order; a room's score is 17 minus its position."""
    objects, rooms = reference.objects(mirror), reference.rooms(mirror)
    spell = lambda name: re.sub(r"[\s_]+", "_", name.strip().lower())
    rows = {}
    for line in (mirror / "clipgraphs" / "gpt_pred.txt").read_text().splitlines():
        head, _, tail = line.partition(":")
        if spell(head) in objects and spell(head) not in rows:
            said = [spell(r) for r in tail.split(",") if spell(r) in rooms]
            ranking = list(dict.fromkeys(said)) + [r for r in rooms if r not in said]
            rows[spell(head)] = [len(rooms) - ranking.index(r) for r in rooms]
    names = [o for o in objects if o in rows]
    return reference.ranking_metrics(np.array([rows[n] for n in names], dtype=float), reference.truth_matrix(mirror, names))


def test_gpt3_rankings_cover_110_objects(real_data, data_mirror):
    result = evaluate_table(GptRankingScores()(), ties="expected")
    assert result.metrics["n_objects"] == 110
    want = gpt3_reference(data_mirror)
    for metric in ("mAP", "hit1", "hit3", "hit5"):
        assert result.metrics[metric] == pytest.approx(want[metric], abs=1e-12), metric
    assert any("110 of 269" in note for note in result.notes)


def test_housekeep_zs_mlm_drops_its_extra_rooms(real_data):
    result = evaluate_table(HousekeepMatrixScores("zs-mlm")(), ties="expected")
    assert result.metrics["n_objects"] == 269
    assert any("dropped rooms" in note and "salon" in note for note in result.notes)
