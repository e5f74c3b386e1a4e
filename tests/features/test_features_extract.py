"""Extraction with random-init open_clip models: shapes, the cache, weights files, bad input."""
from __future__ import annotations

import os

import pytest
import torch
from PIL import Image

from cg.features import FeatureError, read_store
from cg.features.encoders import ClipEncoder, EncoderSpec, load_encoder
from cg.features.extract import extract_features, store_path


@pytest.mark.parametrize("arch, model, dim", [("rn50", "RN50", 1024), ("vit", "ViT-B-32", 512)])
def test_feature_shapes_of_real_architectures(make_cfg, image_tree, arch, model, dim):
    # Real towers at 64 px, one template each and one image per object keep this to seconds.
    for extra in ("1.jpg", "2.jpg"):
        for folder in image_tree.iterdir():
            (folder / extra).unlink()
    cfg = make_cfg(f"images={image_tree}", f"arch.model={model}", f"arch.dim={dim}", "extract.image_size=64",
                   "extract.room_templates=['a photo of a {}.']", "extract.object_templates=['a {}.']",
                   arch=arch, tiny=False)
    summary = extract_features(cfg)
    store = read_store(summary.store)
    assert store.images.shape == (3, dim) and store.rooms.shape == (2, dim) and store.object_text.shape == (3, dim)
    assert torch.allclose(store.images.norm(dim=1), torch.ones(3), atol=1e-5)
    assert store.meta["model"] == model and store.meta["random_init"] and store.room_names == ["kitchen", "childs_room"]


def test_rerun_reuses_the_cache_and_reencodes_only_changed_images(make_cfg, image_tree):
    cfg = make_cfg(f"images={image_tree}")
    first = extract_features(cfg)
    assert (first.images, first.encoded, first.reused) == (9, 9, 0)
    assert first.store == store_path(cfg) and first.store.name == "cg-test-tiny__random-init-seed0.safetensors"
    features = read_store(first.store)
    assert features.object_names == ["apple", "bowl", "towel"] and features.image_ids[0] == "apple/0.jpg"
    assert extract_features(cfg).encoded == 0
    Image.new("RGB", (40, 40), (0, 0, 0)).save(image_tree / "bowl" / "1.jpg")
    Image.new("RGB", (40, 40), (9, 9, 9)).save(image_tree / "towel" / "new.png")
    again = extract_features(cfg)
    assert (again.images, again.encoded, again.reused) == (10, 2, 8)
    updated = read_store(again.store)
    row = updated.image_ids.index("apple/0.jpg")
    assert torch.equal(updated.images[row], features.images[0])  # cached rows are the same features
    assert not torch.equal(updated.images[updated.image_ids.index("bowl/1.jpg")], features.images[4])


def test_interrupted_run_resumes_from_the_last_finished_batch(make_cfg, image_tree, monkeypatch):
    cfg = make_cfg(f"images={image_tree}", "extract.batch_size=4")
    real = ClipEncoder.encode_images
    calls = []

    def fail_second_batch(self, batch):
        calls.append(len(batch))
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(self, batch)

    monkeypatch.setattr(ClipEncoder, "encode_images", fail_second_batch)
    with pytest.raises(KeyboardInterrupt):
        extract_features(cfg)
    assert not store_path(cfg).exists()
    assert not list(store_path(cfg).parent.rglob("*.tmp"))
    monkeypatch.setattr(ClipEncoder, "encode_images", real)
    assert extract_features(cfg).encoded == 5  # the first batch of 4 was cached before the failure


def test_weights_file_reproduces_the_model_that_saved_it(make_cfg, image_tree, tiny_model, tmp_path):
    saved = load_encoder(EncoderSpec(tiny_model, seed=7, device="cpu"))
    torch.save(saved.model.state_dict(), tmp_path / "tiny.pt")
    by_seed = read_store(extract_features(make_cfg(f"images={image_tree}", "seed=7")).store)
    cfg = make_cfg(f"images={image_tree}", f"arch.weights={tmp_path / 'tiny.pt'}", "arch.pretrained=openai")
    from_file = read_store(extract_features(cfg).store)
    assert torch.equal(from_file.images, by_seed.images) and torch.equal(from_file.rooms, by_seed.rooms)
    assert from_file.meta["weights_id"].startswith("sha256-") and from_file.meta["pretrained"] is None
    assert not from_file.meta["random_init"]


def test_bad_weights_files_are_refused(make_cfg, image_tree, tmp_path):
    torch.save({"visual.nope": torch.zeros(2)}, tmp_path / "wrong.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    class Payload:  # a pickle that would run os.system when loaded without weights_only
        def __reduce__(self):
            return os.system, (f"touch {tmp_path / 'ran'}",)

    torch.save({"visual.conv1.weight": Payload()}, tmp_path / "code.pt")
    for name, message in [("wrong.pt", "does not fit the model: .* unexpected"), ("junk.pt", "refused to load"),
                          ("code.pt", "refused to load .*GLOBAL posix.system"), ("absent.pt", "no such file")]:
        with pytest.raises(FeatureError, match=f"arch.weights=.*{name}: {message}") as info:
            extract_features(make_cfg(f"images={image_tree}", f"arch.weights={tmp_path / name}"))
        assert "weights_only=False" not in str(info.value)  # torch's advice would run the payload
    assert not (tmp_path / "ran").exists()


def test_unreadable_images_are_skipped_and_listed(make_cfg, image_tree):
    good = (image_tree / "apple" / "0.jpg").read_bytes()
    (image_tree / "apple" / "cut.jpg").write_bytes(good[: len(good) // 2])
    (image_tree / "bowl" / "fake.png").write_text("not a png")
    Image.new("CMYK", (40, 40), (0, 200, 0, 0)).save(image_tree / "bowl" / "cmyk.jpg")
    Image.new("I;16", (40, 40), 40000).save(image_tree / "towel" / "deep.png")
    Image.new("LA", (40, 40), (90, 10)).save(image_tree / "towel" / "alpha.png")
    summary = extract_features(make_cfg(f"images={image_tree}"))
    assert sorted(image_id for image_id, _ in summary.skipped) == ["apple/cut.jpg", "bowl/fake.png"]
    assert all(reason for _, reason in summary.skipped) and summary.images == 12
    assert {"bowl/cmyk.jpg", "towel/deep.png", "towel/alpha.png"} <= set(read_store(summary.store).image_ids)


def test_empty_folder_and_missing_images_key(make_cfg, tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(FeatureError, match="no images found"):
        extract_features(make_cfg(f"images={tmp_path / 'empty'}"))
    with pytest.raises(FeatureError, match="images=DIR is required"):
        extract_features(make_cfg())


def test_unknown_tag_fails_fast_with_the_valid_tags_and_the_way_out(make_cfg, image_tree):
    cfg = make_cfg(f"images={image_tree}", "arch.model=RN50", "arch.pretrained=bogus", tiny=False)
    with pytest.raises(FeatureError) as info:
        extract_features(cfg)
    message = str(info.value)
    assert "'bogus' is not an open_clip tag for RN50" in message and "openai" in message
    assert "Hugging Face" in message and "arch.weights=/path/to/file" in message


def test_a_failed_hub_download_says_how_to_work_offline(make_cfg, image_tree, monkeypatch):
    calls = []

    def offline(*args, **kwargs):
        calls.append((args, kwargs))
        raise RuntimeError("Failed to download weights for tag 'openai': no network")

    monkeypatch.setattr("open_clip.create_model_and_transforms", offline)
    monkeypatch.setattr("cg.features.encoders._reachable", lambda host: True)  # the hub answers, the download fails
    with pytest.raises(FeatureError, match="arch.pretrained='openai' for RN50: could not load .*no network.*"
                                           "Hugging Face.*arch.weights="):
        extract_features(make_cfg(f"images={image_tree}", "arch.model=RN50", "arch.pretrained=openai", tiny=False))
    assert calls[0][1]["force_quick_gelu"]  # OpenAI's RN50 weights were trained with QuickGELU


@pytest.mark.parametrize("override, message", [
    ("arch.dim=64", "arch.dim=64, but cg-test-tiny gives 32-d features"),
    ("arch.model=NoSuchNet", "arch.model='NoSuchNet' is not an open_clip model"),
    ("extract.precision=fp16", "extract.precision=fp16 needs a CUDA device"),
    ("extract.batch_size=0", "extract.batch_size=0: expected a positive integer"),
    ("extract.rooms=attic", "extract.rooms='attic': expected data or a list"),
    ("extract.room_templates=['no placeholder']", "extract.room_templates: expected a non-empty list"),
])
def test_bad_settings_name_the_key(make_cfg, image_tree, override, message):
    with pytest.raises(FeatureError, match=message):
        extract_features(make_cfg(f"images={image_tree}", override))


def test_random_init_is_seeded_and_leaves_the_global_rng_alone(tiny_model):
    torch.manual_seed(123)
    expected = torch.rand(1)
    torch.manual_seed(123)
    first = load_encoder(EncoderSpec(tiny_model, seed=5, device="cpu"))
    assert torch.equal(torch.rand(1), expected)
    second = load_encoder(EncoderSpec(tiny_model, seed=5, device="cpu"))
    assert all(torch.equal(a, b) for a, b in zip(first.model.state_dict().values(),
                                                 second.model.state_dict().values()))


def test_prompt_embeddings_are_cached_per_encoder(tiny_model, tmp_path):
    from cg.features.cache import FeatureCache

    encoder = load_encoder(EncoderSpec(tiny_model, device="cpu"))
    templates = ["a photo of a {}.", "the {} in a house."]
    first = encoder.encode_texts(["apple", "bowl"], templates, 3, FeatureCache(tmp_path, encoder.key))
    encoded, real = [], encoder.model.encode_text
    encoder.model.encode_text = lambda tokens: encoded.append(len(tokens)) or real(tokens)
    again = encoder.encode_texts(["apple", "bowl"], templates, 3, FeatureCache(tmp_path, encoder.key))
    assert encoded == [] and torch.equal(again, first)  # every prompt read back from the shards on disk
    more = encoder.encode_texts(["towel", "apple"], templates, 3, FeatureCache(tmp_path, encoder.key))
    assert encoded == [2] and torch.equal(more[1], first[0])  # only towel's two prompts were new
    uncached = encoder.encode_texts(["apple", "bowl"], templates, 3)
    assert torch.allclose(uncached, first, atol=1e-6)
