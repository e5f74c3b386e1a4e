"""``cg.report --out DIR`` writes its own files and touches nothing else there."""
from __future__ import annotations

import pytest
from mlflow.tracking import MlflowClient

from cg.report.__main__ import MANIFEST, main
from tests.cli import User, one_line_error
from tests.report.test_report import log_run


@pytest.fixture
def store(tracking_uri) -> str:
    client = MlflowClient(tracking_uri)
    log_run(client, client.create_experiment("clipgraphs"), {"method": "baseline", "encoder": "vit"}, {"test_mAP": 0.5})
    return tracking_uri


def test_files_of_others_are_never_overwritten_or_deleted(store, tmp_path, capsys):
    out = tmp_path / "notes"
    out.mkdir()
    (out / "README.md").write_text("my notes")
    (out / "sweep_mine.png").write_bytes(b"my figure")
    with pytest.raises(SystemExit) as exit_info:
        main(["--out", str(out), "--tracking-uri", store])
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and err.count("\n") == 1
    assert f"--out {out}: README.md already exist and were not written by cg.report" in err
    assert sorted(p.name for p in out.iterdir()) == ["README.md", "sweep_mine.png"]  # nothing written either
    assert (out / "README.md").read_text() == "my notes" and (out / "sweep_mine.png").read_bytes() == b"my figure"


def test_a_rerun_replaces_and_removes_only_what_it_wrote(store, tmp_path):
    out = tmp_path / "reports"
    main(["--out", str(out), "--tracking-uri", store])
    written = set((out / MANIFEST).read_text().split())
    assert written == {p.name for p in out.iterdir()} - {MANIFEST}
    (out / "sweep_gone.png").write_bytes(b"a study since removed")  # as an earlier report wrote it
    (out / MANIFEST).write_text((out / MANIFEST).read_text() + "sweep_gone.png\n../outside.md\n")
    (out / "mine.md").write_text("my notes")
    (tmp_path / "outside.md").write_text("outside the folder")
    main(["--out", str(out), "--tracking-uri", store])
    assert not (out / "sweep_gone.png").exists()  # its own stale figure goes
    assert (out / "mine.md").read_text() == "my notes"  # a user's file stays
    assert (tmp_path / "outside.md").exists()  # a manifest never reaches outside the folder
    assert set((out / MANIFEST).read_text().split()) == written


def test_a_folder_that_cannot_be_written_is_one_line(store, tmp_path, capsys):
    (tmp_path / "a-file").write_text("not a folder")
    out = tmp_path / "a-file" / "reports"
    with pytest.raises(SystemExit) as exit_info:
        main(["--out", str(out), "--tracking-uri", store])
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and err.count("\n") == 1, err
    assert f"--out {out}: cannot write there (Not a directory: {out})" in err
    assert (tmp_path / "a-file").read_text() == "not a folder"


def test_the_command_refuses_a_store_that_does_not_exist(tmp_path):
    user = User(tmp_path)
    done = user.run(f"python -m cg.report --tracking-uri sqlite:///{tmp_path / 'mlfow.db'}", expect=None)
    one_line_error(done, f"tracking URI sqlite:///{tmp_path / 'mlfow.db'}: no such store")
    assert not (tmp_path / "mlfow.db").exists() and not user.outputs.exists()
