"""``cg.report --out DIR`` writes its own files and touches nothing else there."""
from __future__ import annotations

import fcntl
import os
import pty
import struct
import subprocess
import sys
import termios

import pytest
from mlflow.tracking import MlflowClient

from cg.report import reports as report
from cg.report.__main__ import main
from cg.report.reports import BUILDERS, MANIFEST, inputs, write
from tests.cli import ROOT, User, one_line_error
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


def test_a_run_stopped_halfway_leaves_whole_files_and_a_folder_the_next_run_writes(store, tmp_path, monkeypatch):
    """Ctrl-C (or a full disk) while a report writes: every file is the old one or the new one, and the next
    run rewrites the folder, the files the stopped run added included, instead of calling them another's."""
    out, given = tmp_path / "reports", inputs(store, "clipgraphs")
    pages = [build(given) for build in BUILDERS]
    write(out, pages, given)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    pages[0].figures["a_new.png"] = b"a figure the first run did not write"  # sorts early: written before the stop
    written, real = [], report.write_atomically

    def stopped_after_the_new_figure(path, data):
        if written and written[-1] == "a_new.png":
            raise KeyboardInterrupt
        written.append(path.name)
        real(path, data)

    monkeypatch.setattr(report, "write_atomically", stopped_after_the_new_figure)
    with pytest.raises(KeyboardInterrupt):
        write(out, pages, given)
    assert (out / "a_new.png").exists() and "ablations.md" not in written[written.index("a_new.png"):]
    assert all((out / name).read_bytes() == data for name, data in before.items() if name != MANIFEST)
    monkeypatch.setattr(report, "write_atomically", real)
    write(out, pages, given)  # not refused: the stopped run had claimed the new figure
    assert (out / "a_new.png").read_bytes() == b"a figure the first run did not write"
    assert set((out / MANIFEST).read_text().split()) == {p.name for p in out.iterdir()} - {MANIFEST}


def test_in_a_terminal_the_command_shows_the_page_it_builds(store, tmp_path):
    """A progress bar on the terminal's stderr, named after each page's builder; a log file gets none."""
    out, (primary, replica) = tmp_path / "reports", pty.openpty()
    fcntl.ioctl(replica, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 120, 0, 0))  # a window 120 columns wide
    user = User(tmp_path)
    argv = [sys.executable, "-m", "cg.report", "--out", str(out), "--tracking-uri", store]
    with subprocess.Popen(argv, cwd=ROOT, env=user.env(), stdout=subprocess.DEVNULL, stderr=replica) as command:
        os.close(replica)
        seen = b""
        while chunk := _read(primary):
            seen += chunk
    os.close(primary)
    shown = seen.decode(errors="replace")
    assert command.returncode == 0 and f"{len(BUILDERS)}/{len(BUILDERS)}" in shown
    assert "cg.report: " in shown and all(build.__module__.rsplit(".", 1)[-1] in shown for build in BUILDERS)
    piped = user.run(f"python -m cg.report --out {out} --tracking-uri {store}")
    assert piped.stderr == ""


def _read(fd: int) -> bytes:
    try:
        return os.read(fd, 4096)
    except OSError:  # the command exited and closed the terminal's other end
        return b""
