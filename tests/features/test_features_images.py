"""Finding images in a folder and decoding awkward files into RGB."""
from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

from cg.features import FeatureError
from cg.features.images import UnreadableImage, decode_rgb, discover_images


def encoded(image: Image.Image, fmt: str, **options) -> bytes:
    buffer = io.BytesIO()
    image.save(buffer, fmt, **options)
    return buffer.getvalue()


def test_tree_discovery_skips_unknown_folders_and_counts_other_files(image_tree):
    (image_tree / "__MACOSX").mkdir()
    (image_tree / "__MACOSX" / "x.jpg").write_bytes(b"junk")
    (image_tree / "apple" / "notes.txt").write_text("not an image")
    (image_tree / "README").write_text("loose file")
    (image_tree / "bowl" / "more").mkdir()
    (image_tree / "bowl" / "0.jpg").rename(image_tree / "bowl" / "more" / "0.JPG")
    found = discover_images(image_tree, {"apple", "bowl", "towel"})
    assert found.skipped_folders == ["__MACOSX"] and found.ignored_files == 2
    assert [e.image_id for e in found.entries][:6] == [
        "apple/0.jpg", "apple/1.jpg", "apple/2.jpg", "bowl/1.jpg", "bowl/2.jpg", "bowl/more/0.JPG"]
    assert {e.object for e in found.entries} == {"apple", "bowl", "towel"} and found.entries[0].split is None
    assert len(discover_images(image_tree, None).entries) == 10  # every folder is an object


def test_split_folders_inside_an_object_give_the_split(image_tree):
    for split in ("train", "other"):
        (image_tree / "towel" / split).mkdir()
    (image_tree / "towel" / "0.jpg").rename(image_tree / "towel" / "train" / "0.jpg")
    (image_tree / "towel" / "1.jpg").rename(image_tree / "towel" / "other" / "1.jpg")
    found = discover_images(image_tree, {"towel"})
    assert [(e.image_id, e.split) for e in found.entries] == [
        ("towel/2.jpg", None), ("towel/other/1.jpg", None), ("towel/train/0.jpg", "train")]


def test_empty_or_missing_folder_is_a_clear_error(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(FeatureError, match="images=.*empty: no images found"):
        discover_images(tmp_path / "empty")
    (tmp_path / "empty" / "apple").mkdir()
    (tmp_path / "empty" / "apple" / "a.txt").write_text("x")
    with pytest.raises(FeatureError, match="no images found"):
        discover_images(tmp_path / "empty")
    with pytest.raises(FeatureError, match="missing: not a folder"):
        discover_images(tmp_path / "missing")


def test_mapping_file_gives_objects_and_splits(image_tree, tmp_path):
    mapping = tmp_path / "map.csv"
    mapping.write_text("path,object,split\napple/0.jpg,bowl,test\ntowel/1.jpg,towel,\n")
    found = discover_images(image_tree, {"bowl", "towel"}, mapping)
    assert [(e.image_id, e.object, e.split) for e in found.entries] == [
        ("apple/0.jpg", "bowl", "test"), ("towel/1.jpg", "towel", None)]


@pytest.mark.parametrize("rows, message", [
    ("file,label\napple/0.jpg,apple\n", "expected a CSV with a header 'path,object"),
    ("path,object\napple/9.jpg,apple\n", "line 2: path 'apple/9.jpg' is not a file"),
    ("path,object\napple/0.jpg,apple\napple/0.jpg,apple\n", "line 3: path 'apple/0.jpg' is listed twice"),
    ("path,object\napple/0.jpg,pear\n", "line 2: object 'pear' is not a known object"),
    ("path,object,split\napple/0.jpg,apple,dev\n", "line 2: split 'dev' is not one of"),
])
def test_bad_mapping_rows_name_file_and_line(image_tree, tmp_path, rows, message):
    mapping = tmp_path / "map.csv"
    mapping.write_text(rows)
    with pytest.raises(FeatureError, match=f"extract.mapping=.*map.csv.*{message}"):
        discover_images(image_tree, {"apple"}, mapping)


def test_cmyk_and_grayscale_and_palette_become_rgb():
    cmyk = decode_rgb(encoded(Image.new("CMYK", (16, 16), (0, 255, 255, 0)), "JPEG"))
    assert cmyk.mode == "RGB" and np.allclose(cmyk.getpixel((8, 8)), (255, 0, 0), atol=8)
    gray = decode_rgb(encoded(Image.new("L", (16, 16), 100), "PNG"))
    assert gray.mode == "RGB" and gray.getpixel((3, 3)) == (100, 100, 100)
    palette = decode_rgb(encoded(Image.new("RGB", (8, 8), (0, 0, 200)).convert("P"), "GIF"))
    assert palette.mode == "RGB" and palette.getpixel((1, 1))[2] > 150


def test_transparent_pixels_go_onto_white():
    rgba = Image.new("RGBA", (8, 8), (255, 0, 0, 0))
    rgba.putpixel((0, 0), (0, 0, 255, 255))
    rgb = decode_rgb(encoded(rgba, "PNG"))
    assert rgb.getpixel((5, 5)) == (255, 255, 255) and rgb.getpixel((0, 0)) == (0, 0, 255)
    la = decode_rgb(encoded(Image.new("LA", (4, 4), (0, 128)), "PNG"))
    assert la.getpixel((1, 1)) == (127, 127, 127)


def test_sixteen_and_thirty_two_bit_images_are_scaled_not_clipped():
    levels = np.array([[0, 257 * 100], [65535, 30000]], dtype=np.uint16)
    png = decode_rgb(encoded(Image.fromarray(levels), "PNG"))  # opens as 'I;16'
    assert [png.getpixel(xy)[0] for xy in [(0, 0), (1, 0), (0, 1), (1, 1)]] == [0, 100, 255, round(30000 / 257)]
    tiff = decode_rgb(encoded(Image.fromarray(levels.astype(np.int32)), "TIFF"))  # opens as 'I'
    assert tiff.getpixel((1, 0)) == (100, 100, 100)


def test_truncated_corrupt_and_unknown_files_raise_unreadable():
    jpeg = encoded(Image.effect_noise((64, 64), 40).convert("RGB"), "JPEG")
    for data in (jpeg[: len(jpeg) // 2], b"\xff\xd8\xff" + b"\x00" * 100, b"plain text, not an image", b""):
        with pytest.raises(UnreadableImage) as info:
            decode_rgb(data)
        assert "BytesIO" not in str(info.value)  # Pillow's name for the buffer means nothing to a user


def test_huge_images_are_downscaled_within_the_pixel_budget():
    image = decode_rgb(encoded(Image.new("RGB", (400, 200), (10, 200, 30)), "JPEG"), max_pixels=5000)
    assert image.width * image.height <= 5000 and image.width == 2 * image.height
    png = decode_rgb(encoded(Image.new("I;16", (300, 300), 65535), "PNG"), max_pixels=900)
    assert png.size == (30, 30) and png.getpixel((0, 0)) == (255, 255, 255)


def test_decompression_bombs_are_refused(monkeypatch):
    monkeypatch.setattr(Image, "MAX_IMAGE_PIXELS", 1000)  # Pillow refuses images over twice its limit
    with pytest.raises(UnreadableImage, match="DecompressionBombError"):
        decode_rgb(encoded(Image.new("RGB", (100, 100)), "PNG"))
