"""python -m cg.data fetch / verify."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from cg.data.__main__ import main


def test_fetch_then_verify(tmp_path: Path, data_mirror: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cache = str(tmp_path / "cache")
    assert main(["fetch", "--source", str(data_mirror), "--dest", cache, "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "fetched: clipgraphs/objects.txt" in out and "25 fetched into" in out
    assert main(["fetch", "--source", str(data_mirror), "--dest", cache, "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "up to date: clipgraphs/objects.txt" in out and "0 fetched into" in out
    assert main(["verify", "--dest", cache]) == 0
    assert "25 files verified" in capsys.readouterr().out


def test_verify_reports_a_tampered_file(tmp_path: Path, data_mirror: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cache = tmp_path / "cache"
    assert main(["fetch", "--source", str(data_mirror), "--dest", str(cache), "--quiet"]) == 0
    (cache / "clipgraphs/rooms.txt").write_text("kitchen\n")
    with pytest.raises(SystemExit) as exit_info:
        main(["verify", "--dest", str(cache)])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith("error: 1 of 25 cached files") and "clipgraphs/rooms.txt: expected 178 bytes" in err


def test_failure_exits_nonzero_without_traceback(tmp_path: Path) -> None:
    env = {**os.environ, "CG_DATA_DIR": str(tmp_path / "empty")}
    done = subprocess.run(
        [sys.executable, "-m", "cg.data", "verify"], capture_output=True, text=True, env=env, timeout=60, check=False
    )
    assert done.returncode == 2 and done.stderr.count("\n") == 1
    assert "25 of 25 cached files are missing or bad" in done.stderr and "Traceback" not in done.stderr


def test_a_file_as_the_cache_folder_is_one_line(tmp_path: Path, data_mirror: Path, capsys) -> None:
    (tmp_path / "afile").write_text("mine")
    with pytest.raises(SystemExit) as exit_info:
        main(["fetch", "--source", str(data_mirror), "--dest", str(tmp_path / "afile"), "--quiet"])
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and err == f"error: --dest {tmp_path / 'afile'}: is a file, expected a folder for the data cache\n"
    assert (tmp_path / "afile").read_text() == "mine"
