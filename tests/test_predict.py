"""``python -m cg.predict`` on files and runs it did not make: a bundle is data and never chooses code to run."""
from __future__ import annotations

import json
import os

import pytest
import torch
from mlflow.tracking import MlflowClient
from omegaconf import OmegaConf

from cg.model.encoders import GCNEncoder
from cg.predict.__main__ import main
from tests.cli import User, one_line_error
from tests.conftest import new_store

ROOMS = [f"room_{i}" for i in range(17)]
NET = {"_target_": "cg.model.encoders.GCNEncoder", "in_dim": 8, "hidden": [6], "out_dim": 4, "dropout": 0.0,
       "negative_slope": 0.2}


def bundle(net: dict | None = None) -> dict:
    """A bundle as a trained run saves it, for a small network; ``net`` replaces its network config."""
    torch.manual_seed(0)
    model = GCNEncoder(**{k: v for k, v in NET.items() if k != "_target_"})
    return {"state_dict": model.state_dict(), "net": net or dict(NET), "rooms": torch.randn(17, 4),
            "room_names": ROOMS, "objects": ["bowl", "whisk"], "object_text": torch.randn(2, 8),
            "config": OmegaConf.to_yaml({"arch": {"model": "RN50"}})}


def predict(path, capsys, *extra: str) -> tuple[int, str, str]:
    try:
        main(["--checkpoint", str(path), "--text", "bowl", *extra])
        code = 0
    except SystemExit as exit_info:
        code = exit_info.code
    out, err = capsys.readouterr()
    return code, out, err


def test_a_bundle_of_ours_answers_a_known_name(tmp_path, capsys):
    torch.save(bundle(), tmp_path / "predictor.pt")
    code, out, err = predict(tmp_path / "predictor.pt", capsys, "--json")
    assert code == 0 and err == "" and sorted(row["room"] for row in json.loads(out)) == sorted(ROOMS)


@pytest.fixture
def victims(tmp_path) -> dict:
    (tmp_path / "victim.txt").write_text("precious")
    (tmp_path / "other.txt").write_text("overwrite with this")
    return {"victim": tmp_path / "victim.txt", "source": tmp_path / "other.txt", "mark": tmp_path / "ran"}


def crafted(victims: dict) -> dict[str, dict]:
    return {
        "builtins.open": {"_target_": "builtins.open", "file": str(victims["victim"]), "mode": "w"},
        "shutil.copyfile": {"_target_": "shutil.copyfile", "src": str(victims["source"]),
                            "dst": str(victims["victim"])},
        "os.system": {"_target_": "os.system", "command": f"touch {victims['mark']}"},
        "collections.OrderedDict": {"_target_": "collections.OrderedDict"},  # a class, but not a model of ours
    }


@pytest.mark.parametrize("target", ["builtins.open", "shutil.copyfile", "os.system", "collections.OrderedDict"])
def test_a_crafted_target_is_refused_before_anything_is_called(tmp_path, capsys, victims, target):
    path = tmp_path / "crafted.pt"
    torch.save(bundle(crafted(victims)[target]), path)
    code, _, err = predict(path, capsys)
    assert code == 2 and err.count("\n") == 1
    assert f"{path}: refused to build model.net._target_='{target}'" in err
    assert victims["victim"].read_text() == "precious" and not victims["mark"].exists()


@pytest.mark.parametrize("extra, refused", [
    ("nested", "refused model.net keys ['in_dim']"), ("_args_", "refused model.net keys ['_args_']"),
    ("_partial_", "refused model.net keys ['_partial_']"),
])
def test_a_call_hidden_inside_our_own_target_is_refused(tmp_path, capsys, victims, extra, refused):
    command = f"touch {victims['mark']}"
    hidden = {"nested": {"in_dim": {"_target_": "os.system", "command": command}}, "_args_": {"_args_": [command]},
              "_partial_": {"_partial_": True}}[extra]
    torch.save(bundle({**NET, **hidden}), tmp_path / "crafted.pt")
    code, _, err = predict(tmp_path / "crafted.pt", capsys)
    assert code == 2 and refused in err and not victims["mark"].exists()


def test_a_pickle_that_would_run_code_is_refused(tmp_path, capsys, victims):
    class Payload:
        def __reduce__(self):
            return os.system, (f"touch {victims['mark']}",)

    torch.save({**bundle(), "rooms": Payload()}, tmp_path / "pickled.pt")
    code, _, err = predict(tmp_path / "pickled.pt", capsys)
    assert code == 2 and "refused to load (Trying to load unsupported GLOBAL posix.system" in err
    assert "weights_only=False" not in err and not victims["mark"].exists()


@pytest.mark.parametrize("write, message", [
    (None, "cannot read it (No such file or directory)"),
    (lambda path: path.write_text("junk\n"), "not a torch file (an unknown format)"),  # legacy format's magic lookup
    (lambda path: path.mkdir(), "cannot read it (Is a directory)"),
], ids=["absent", "text", "folder"])
def test_a_checkpoint_that_is_no_torch_file_is_named(tmp_path, capsys, write, message):
    path = tmp_path / "predictor.pt"
    if write:
        write(path)
    code, _, err = predict(path, capsys)
    assert code == 2 and err == f"error: {path}: {message}\n", err


def test_from_a_fresh_interpreter(tmp_path, victims):
    torch.save(bundle(crafted(victims)["builtins.open"]), tmp_path / "crafted.pt")
    done = User(tmp_path).run(f"python -m cg.predict --checkpoint {tmp_path / 'crafted.pt'} --text bowl", expect=None)
    one_line_error(done, str(tmp_path / "crafted.pt"), "refused to build model.net._target_='builtins.open'")
    assert victims["victim"].read_text() == "precious"


@pytest.fixture
def store(empty_store, tmp_path) -> tuple[str, str]:
    """A store holding one finished baseline run (which has no predictor.pt)."""
    uri = new_store(empty_store, tmp_path / "mlflow.db")
    client = MlflowClient(uri)
    run = client.create_run(client.create_experiment("clipgraphs"))
    client.log_param(run.info.run_id, "method", "baseline")
    client.set_terminated(run.info.run_id, "FINISHED")
    return uri, run.info.run_id


@pytest.mark.parametrize("argv, message", [
    (["--run", "deadbeef", "--text", "bowl"], "--run deadbeef: no such run in sqlite:///"),
    (["--run", "{run}", "--text", "bowl"], "the run (method=baseline) has no predictor.pt"),
    (["--run", "{run}", "--text", "bowl", "--tracking-uri", "sqlite:///{tmp}/mlfow.db"], "no such store"),
    (["--checkpoint", "{tmp}/predictor.pt", "--text", "  "], "--text '': expected the name of an object"),
    (["--checkpoint", "{tmp}/predictor.pt", "--image", "{tmp}/absent.jpg"], "--image {tmp}/absent.jpg: "),
    (["--checkpoint", "{tmp}/predictor.pt", "--text", "a lamp", "train.lr=1"], "override 'train.lr=1': expected"),
])
def test_bad_input_is_one_line(store, tmp_path, capsys, argv, message):
    uri, run_id = store
    torch.save(bundle(), tmp_path / "predictor.pt")
    fill = lambda text: text.format(run=run_id, tmp=tmp_path)  # noqa: E731
    argv = [fill(a) for a in argv]
    if "--tracking-uri" not in argv:
        argv += ["--tracking-uri", uri]
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and err.count("\n") == 1 and fill(message) in err, err
    assert not (tmp_path / "mlfow.db").exists()  # a mistyped store is not created
