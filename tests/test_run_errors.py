"""``python -m cg.run`` on bad input: one line on stderr, exit code 2, no traceback, and no MLflow run.

Each case goes through the command's own entry (``cg.run.cli`` with ``sys.argv`` as a shell sets it); the
fresh-interpreter form is in ``tests/test_entry_points.py`` and below for two of them."""
from __future__ import annotations

import sys

import pytest
from hydra.core.global_hydra import GlobalHydra
from safetensors import safe_open
from safetensors.torch import save_file

from cg import data
from cg.features.synth import synth_store
from cg.run import cli
from tests.cli import User, one_line_error


@pytest.fixture
def shell(real_data, tmp_path, monkeypatch, capsys):
    """Runs ``python -m cg.run ARGS`` in this process; returns (exit code, stderr, runs in the store)."""
    store = tmp_path / "mlflow.db"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{store}")
    monkeypatch.setenv("CG_OUTPUT_DIR", str(tmp_path / "outputs"))
    monkeypatch.setenv("HYDRA_FULL_ERROR", "0")  # cli() sets it; the test puts it back

    def run(*args: str) -> tuple[int, str, bool]:
        GlobalHydra.instance().clear()
        monkeypatch.setattr(sys, "argv", ["cg/run.py", "train.epochs=3", "train.progress=false", *args])
        with pytest.raises(SystemExit) as exit_info:
            cli()
        GlobalHydra.instance().clear()
        return exit_info.value.code, capsys.readouterr().err, store.exists()

    return run


def write_store(path, dim: int, edit=None) -> str:
    """A store of the 269 objects (2 images each) and 17 rooms, ``edit``ed after it was written (as a file
    damaged or made elsewhere would be)."""
    synth_store(path, data.objects(), data.rooms(), 2, dim, seed=0, object_room=data.ground_truth())
    if edit is not None:
        with safe_open(path, "pt") as handle:
            tensors, metadata = {k: handle.get_tensor(k) for k in handle.keys()}, handle.metadata()
        edit(tensors)
        save_file(tensors, path, metadata=metadata)
    return str(path)


def _nan(tensors):
    tensors["images"][3, 0] = float("nan")


def _zero(tensors):
    tensors["images"][5] = 0.0


CASES = [
    (["sampling.k=-1"], "sampling.k=-1: expected a finite value > 0"),
    (["sampling.k=abc"], "sampling.k='abc': expected an integer"),
    (["loss.temperature=0"], "loss.temperature=0.0: expected a finite value > 0"),
    (["train.lr=nan"], "train.lr=nan: expected a finite number"),
    (["train.lr=inf"], "train.lr=inf: expected a finite number"),
    (["protocol.split.folds=1000"], "protocol.split.folds=1000: expected at most one fold per object (269 objects)"),
    (["evaluate.ties=bogus"], "evaluate.ties='bogus': expected one of expected, pessimistic, optimistic, index"),
    (["model.init=bogus"], "model.init='bogus': expected one of null, released"),
    (["model.init=released", "arch=rn50"], "model.init=released with arch=rn50: expected arch=vit"),
    (["images=/nonexistent/irona"], "images='/nonexistent/irona': expected an existing image folder"),
    (["sampling.k=10000"], "sampling.k=10000: expected at most 85, the training nodes outside room"),
    (["sampling=object_anchor", "sampling.k=17"], "sampling.k=17: expected at most 16 negative rooms"),
    (["edges.negative_weights=error"], "edges.negative_weights=error: the graph has 3516 negative edge weights"),
    (["arch=nope"], "Could not find 'arch/nope' Available options in 'arch': convnext ensemble_concat ensemble_mean rn50 vit"),
    (["sampling.kk=3"], "Could not override 'sampling.kk'"),
    (["+sampling.kk=3"], "sampling.kk: not a key of this config group"),
    (["model.net.dropout=1.5"], "model.net.dropout=1.5: expected a probability in [0, 1)"),
    (["model=room_nodes", "model.net.n_rooms=5"], "model.net.n_rooms=5: expected the data's 17 rooms"),
]


@pytest.mark.parametrize("args, message", CASES, ids=[" ".join(a) for a, _ in CASES])
def test_a_bad_value_is_one_line_and_no_run(shell, args, message):
    code, err, store_made = shell(*args)
    assert code == 2 and err.count("\n") == 1 and err.startswith("error: ") and message in err, err
    assert not store_made  # refused before MLflow was opened: no run, not even an empty store


@pytest.mark.parametrize("dim, edit, message", [
    (1024, _nan, "field 'images' holds NaN or infinite values"),
    (1024, _zero, "1 node rows are all-zero (first: "),
    (512, None, "node features are (538, 512), expected 1024 wide (arch.dim=1024)"),
], ids=["nan", "zero-row", "width"])
def test_a_bad_feature_store_is_one_line_and_no_run(shell, tmp_path, dim, edit, message):
    store = write_store(tmp_path / "store.safetensors", dim, edit)
    code, err, store_made = shell("features=images", f"extract.store={store}", "protocol=seen")
    assert code == 2 and err.count("\n") == 1 and message in err and store in err, err
    assert not store_made


@pytest.mark.parametrize("names, message", [
    (lambda objects, rooms: ([*objects[:-1], "unicorn"], rooms), "objects ['unicorn'] are not in objects.txt"),
    (lambda objects, rooms: (objects, rooms[::-1]), "room rows ['utility_room', "),
], ids=["unknown-object", "room-order"])
def test_a_store_of_other_objects_or_rooms_is_one_line_and_no_run(shell, tmp_path, names, message):
    store = tmp_path / "store.safetensors"  # made elsewhere, e.g. extracted with extract.objects=folders
    objects, rooms = names(data.objects(), data.rooms())
    synth_store(store, objects, rooms, 2, 1024, seed=0)
    code, err, store_made = shell("features=images", f"extract.store={store}", "protocol=seen")
    assert code == 2 and err.count("\n") == 1 and message in err and str(store) in err, err
    assert not store_made


def test_an_internal_error_keeps_its_traceback(shell, monkeypatch):
    def broken(*args, **kwargs):
        raise RuntimeError("a bug of ours")

    monkeypatch.setattr("cg.train.trainer.build_graph", broken)
    GlobalHydra.instance().clear()
    monkeypatch.setattr(sys, "argv", ["cg/run.py", "train.epochs=3"])
    with pytest.raises(RuntimeError, match="a bug of ours"):  # not turned into a one-line exit 2
        cli()
    GlobalHydra.instance().clear()


@pytest.mark.parametrize("args, message", [
    ("sampling.k=-1", "sampling.k=-1: expected a finite value > 0"),
    ("protocol.split.folds=2", "protocol.split.folds=2: expected an integer >= 3"),
    ("tracking.uri=http://127.0.0.1:1", "tracking URI http://127.0.0.1:1: no store answers there (Connection refused)"),
])
def test_from_a_fresh_interpreter(real_data, tmp_path, args, message):
    user = User(tmp_path)
    one_line_error(user.run(f"python -m cg.run {args}", expect=None), message)
    assert not user.store.exists()


@pytest.mark.parametrize("key, args", [("CG_OUTPUT_DIR", ()), ("paths.output_dir", ()), ("hydra.run.dir", ()),
                                       ("hydra.sweep.dir", ("-m", "seed=0"))])
def test_an_output_folder_under_a_file_is_one_line_before_hydra_makes_the_job_folder(shell, tmp_path, monkeypatch,
                                                                                    key, args):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    if key == "CG_OUTPUT_DIR":
        monkeypatch.setenv(key, str(blocker / "out"))
    else:
        args = (*args, f"{key}={blocker / 'out'}")
    code, err, store_made = shell(*args)
    assert code == 2 and not store_made
    assert err == f"error: {key}='{blocker / 'out'}': expected a folder, or one that can be made ({blocker} is a file)\n"
    assert [p.name for p in tmp_path.iterdir()] == ["a-file"]  # no job folder either


def test_a_bad_job_of_a_multirun_fails_alone(real_data, tmp_path):
    user = User(tmp_path)
    done = user.run("python -m cg.run -m sampling=object_anchor,room_anchor sampling.k=20 train.epochs=3 "
                    "train.progress=false train.tsne=false", expect=None)
    one_line_error(done, "job 0 (sampling=object_anchor sampling.k=20 train.epochs=3", "expected at most 16")
    (parent,) = user.runs("name like 'multirun%'")
    jobs = user.runs("name not like 'multirun%'")
    assert parent["status"] == "FAILED" and user.tags(parent["run_uuid"])["cg.failed_jobs"] == "0"
    # the other job ran to its end and kept its run
    assert [(user.params(j["run_uuid"])["sampling"], j["status"]) for j in jobs] == [("room_anchor", "FINISHED")]


@pytest.mark.parametrize("args, message", [
    ("sampling.k=-1,5", "sampling.k=-1: expected a finite value > 0"),
    ("sampling.k=5,6 loss.temperature=0.1,0", "loss.temperature=0.0: expected a finite value > 0"),
    ("sampling.k=5,-1 hydra/launcher=parallel", "sampling.k=-1: expected a finite value > 0"),
], ids=["first job", "a later axis value", "parallel launcher"])
def test_a_multirun_value_the_schema_refuses_stops_it_before_any_run(real_data, tmp_path, args, message):
    user = User(tmp_path)
    done = user.run(f"python -m cg.run -m {args} train.epochs=3 train.progress=false", expect=None)
    one_line_error(done, message, "(in the multirun job ")
    assert "Traceback" not in done.stderr and not user.store.exists()  # no parent run, no job's run
    assert not (user.outputs / "multirun").exists()  # nor a sweep folder
