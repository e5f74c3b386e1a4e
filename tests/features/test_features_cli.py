"""``python -m cg.features``: synth, extract (real Hydra composition), errors as one line with exit 2."""
from __future__ import annotations

import pytest
from PIL import Image

from cg.features import read_store
from cg.features.__main__ import main


def test_synth_writes_distinct_images_per_object(tmp_path, capsys):
    assert main(["synth", "--out", str(tmp_path / "t"), "--objects", "3", "--images-per-object", "2",
                 "--size", "24", "--seed", "4", "--generic-names"]) == 0
    assert "wrote 6 images of 3 objects" in capsys.readouterr().out
    files = sorted(p.relative_to(tmp_path / "t").as_posix() for p in (tmp_path / "t").rglob("*.jpg"))
    assert files == [f"object_00{i}/{j}.jpg" for i in range(3) for j in range(2)]
    pixels = {f: Image.open(tmp_path / "t" / f).tobytes() for f in files}
    assert len(set(pixels.values())) == 6 and Image.open(tmp_path / "t" / files[0]).size == (24, 24)
    main(["synth", "--out", str(tmp_path / "again"), "--objects", "3", "--images-per-object", "2",
          "--size", "24", "--seed", "4", "--generic-names"])
    assert all((tmp_path / "again" / f).read_bytes() == (tmp_path / "t" / f).read_bytes() for f in files)


def test_synth_can_use_the_real_object_names(real_data, tmp_path):
    assert main(["synth", "--out", str(tmp_path), "--objects", "2",
                 "--images-per-object", "1"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["action_figure", "adjustable_wrench"]


def test_synth_into_a_folder_it_cannot_make_is_one_line(tmp_path, capsys):
    (tmp_path / "file").write_text("")
    out = tmp_path / "file" / "tree"
    with pytest.raises(SystemExit) as stopped:
        main(["synth", "--out", str(out), "--objects", "1", "--generic-names"])
    assert stopped.value.code == 2
    assert capsys.readouterr().err == f"error: --out {out}: cannot write there (Not a directory: {out / 'object_000'})\n"


def test_extract_composes_config_yaml_with_overrides(tiny_model, image_tree, tmp_path, capsys):
    overrides = [f"images={image_tree}", f"arch.model={tiny_model}", "arch.pretrained=null", "arch.dim=32",
                 "extract.objects=folders", "extract.rooms=[kitchen,bathroom]", "extract.device=cpu",
                 f"paths.features_dir={tmp_path / 'f'}"]
    assert main(["extract", *overrides]) == 0
    assert "images: 9 (9 encoded, 0 from the cache)" in capsys.readouterr().out
    assert main(["extract", *overrides]) == 0
    out = capsys.readouterr().out
    assert "images: 9 (0 encoded, 9 from the cache)" in out
    store = read_store(out.splitlines()[0].removeprefix("store: "))
    assert store.room_names == ["kitchen", "bathroom"] and store.meta["model"] == tiny_model


def test_errors_are_one_line_and_exit_2(tmp_path, capsys):
    (tmp_path / "afile").write_text("")
    for argv, message in [(["extract", f"images={tmp_path / 'afile'}", "arch.pretrained=nope"],
                           f"images='{tmp_path / 'afile'}': expected an existing image folder"),
                          (["extract", "no_such_key=1"], "Could not override 'no_such_key'"),
                          (["extract", "arch=nope"], "Could not find 'arch/nope' Available options in 'arch':")]:
        with pytest.raises(SystemExit) as exit_info:
            main(argv)
        err = capsys.readouterr().err
        assert exit_info.value.code == 2 and err.count("\n") == 1 and err.startswith("error: ") and message in err
        assert "search path" not in err  # Hydra's search-path dump is dropped
