"""``python -m cg.rerun`` finds a run whose numbers no longer come out of its own command."""
from __future__ import annotations

import pytest
from mlflow.tracking import MlflowClient

from cg.rerun.__main__ import main
from cg.tracking.store import open_store
from tests.cli import User, one_line_error


def test_a_perturbed_run_is_found_and_the_others_reproduce(real_data, tmp_path):
    user = User(tmp_path)
    user.run("python -m cg.run -m method=baseline encoder=vit,glove")
    user.run("python -m cg.run train.epochs=6 train.tsne=false train.progress=false")
    runs = {r["name"]: r["run_uuid"] for r in user.runs("name not like 'multirun%'")}
    assert sorted(runs) == ["baseline·glove", "baseline·vit", "gcn·vit·s0"]
    client = MlflowClient(user.uri)
    perturbed = runs["gcn·vit·s0"]
    client.log_metric(perturbed, "test_mAP", user.metric(perturbed, "test_mAP") + 0.01, step=1)  # a drifted number
    foreign = recorded(user, "python -m cg.run method=baseline encoder.source._target_=os.system")
    gone = recorded(user, "python -m cg.run method=baseline model=no_such_model")  # an option since removed
    not_a_job = recorded(user, "python -m cg.sweep sweeps/temperature_k.yaml")
    # what +experiment=ours_unseen logged before its recipe moved to mixed labels: today's recipe is another run
    stale = recorded(user, "python -m cg.run +experiment=ours_unseen arch=rn50",
                     {"method": "prototypes", "labels": "released", "arch": "rn50"}, commit="c0ffee0123456789")

    done = user.run("python -m cg.rerun --all", expect=1)
    lines = {line.split()[2].rstrip(":"): line for line in done.stdout.splitlines() if line.startswith("[")}
    assert f"refused: run {foreign}: refused _target_='os.system'" in lines[foreign]  # the others still rerun
    assert "refused: " in lines[gone] and "no_such_model" in lines[gone]
    assert "refused: " in lines[not_a_job] and "is not a python -m cg.run job" in lines[not_a_job]
    assert lines[stale].endswith(f"refused: run {stale}: its command composes another config on this checkout "
                                 "than it ran (labels: 'released' then, 'mixed' now); expected the conf/ of its "
                                 "commit, c0ffee012345")
    assert lines[perturbed].split(": ", 1)[1].startswith("DIFFERS: max |diff| 0.01 (test_mAP; 1 metrics)")
    for name in ("baseline·vit", "baseline·glove"):
        assert ": exact (" in lines[runs[name]]
        machine = lines[runs[name]].split("| machine ")[1].split(" | ")[0]
        assert " -> " not in machine  # the same machine on both sides, named once
    assert done.stdout.strip().splitlines()[-1].startswith("2 of 3 runs reproduced exactly; 4 refused")
    reruns = User(tmp_path / "outputs" / "rerun").runs()  # the scratch store, not the user's
    assert len(reruns) == 3 and len(user.runs()) == 8

    page = user.run("python -m cg.rerun --page baselines.md --sample 1 --seed 3")
    assert page.stdout.strip().splitlines()[-1].startswith("1 of 1 runs reproduced exactly")


def test_a_command_naming_a_foreign_target_is_refused(real_data, tmp_path):
    """A run whose recorded command was edited in the store (anyone who can write the store can)."""
    user = User(tmp_path)
    fine = recorded(user, "python -m cg.run method=baseline encoder=glove")  # named first: checked, not rerun
    run_id = recorded(user, "python -m cg.run method=baseline encoder.source._target_=os.system")
    done = user.run(f"python -m cg.rerun --run {fine} --run {run_id}", expect=None)
    one_line_error(done, f"run {run_id}: refused _target_='os.system'")
    assert len(user.runs()) == 2 and not (tmp_path / "outputs" / "rerun").exists()  # nothing ran


def test_an_override_that_does_not_compose_is_one_line_before_any_rerun(real_data, tmp_path):
    user = User(tmp_path)
    recorded(user, "python -m cg.run method=baseline encoder=glove")
    done = user.run("python -m cg.rerun --all no_such_key=1", expect=None)
    one_line_error(done, "no_such_key")
    assert not (tmp_path / "outputs" / "rerun").exists()


def recorded(user: User, command: str, params: dict[str, str] | None = None, commit: str | None = None) -> str:
    """A finished job run recorded with ``command`` and ``params`` (as anyone who can write the store can, or an
    older checkout did), without running it."""
    client, experiment = open_store(user.uri, "clipgraphs")
    tags = {"cg.command": command, "cg.role": "job", **({"cg.commit": commit} if commit else {})}
    run_id = client.create_run(experiment, tags=tags).info.run_id
    for key, value in (params or {}).items():
        client.log_param(run_id, key, value)
    client.set_terminated(run_id, "FINISHED")
    return run_id


def test_a_run_id_the_store_does_not_hold_is_one_line(tmp_path):
    user = User(tmp_path)
    open_store(user.uri, "clipgraphs")  # a store with its experiment, and no such run
    done = user.run(f"python -m cg.rerun --run 0123abcd --tracking-uri {user.uri}", expect=None)
    one_line_error(done, f"--run 0123abcd: no such run in {user.uri}")


@pytest.mark.parametrize("args", [["--sample", "-3"], ["--sample", "0"], ["--threads", "0"]])
def test_a_count_below_one_is_refused_before_the_store_is_read(tmp_path, capsys, args):
    missing = f"sqlite:///{tmp_path / 'absent.db'}"  # refused first: the store is never opened
    with pytest.raises(SystemExit) as stopped:
        main(["--all", "--tracking-uri", missing, *args])
    assert stopped.value.code == 2 and capsys.readouterr().err == f"error: {' '.join(args)}: expected >= 1\n"
