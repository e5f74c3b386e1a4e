"""Table I, the GPT-3 row and Housekeep's matrices on the real data, through the public loaders."""
from importlib import resources

import pytest
import yaml

from cg.evaluate.baselines import GptRankingScores, HousekeepMatrixScores, TextEmbeddingScores, evaluate_table

PAPER = yaml.safe_load(resources.files("cg.report").joinpath("paper.yaml").read_text())["table1"]


@pytest.mark.parametrize("encoder, embeddings", [
    ("vit", "clip_ViT-H_14"), ("rn50", "clip_RN50"), ("convnext", "clip_convnext_base"), ("roberta", "roberta"),
])
def test_table1_matches_the_paper(real_data, encoder, embeddings):
    result = evaluate_table(TextEmbeddingScores(embeddings)(), ties="expected")
    assert result.metrics["n_objects"] == 269
    for metric, published in PAPER[encoder].items():
        assert result.metrics[metric] == pytest.approx(published, abs=0.005), metric


def test_glove_map_matches_and_ties_are_reported(real_data):
    result = evaluate_table(TextEmbeddingScores("glove")(), ties="expected")
    assert result.metrics["mAP"] == pytest.approx(PAPER["glove"]["mAP"], abs=0.005)
    assert any("all zeros" in note for note in result.notes)
    # the policies bracket each other: pessimistic <= expected <= optimistic
    for k in (1, 3, 5):
        assert result.metrics[f"hit{k}_pessimistic"] <= result.metrics[f"hit{k}"] <= result.metrics[f"hit{k}_optimistic"]


def test_gpt3_rankings_cover_110_objects(real_data):
    result = evaluate_table(GptRankingScores()(), ties="expected")
    assert result.metrics["n_objects"] == 110
    assert 0.3 < result.metrics["mAP"] <= 1.0
    assert any("110 of 269" in note for note in result.notes)


def test_housekeep_zs_mlm_drops_its_extra_rooms(real_data):
    result = evaluate_table(HousekeepMatrixScores("zs-mlm")(), ties="expected")
    assert result.metrics["n_objects"] == 269
    assert any("dropped rooms" in note and "salon" in note for note in result.notes)
