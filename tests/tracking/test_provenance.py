"""Where a run came from, as ``mlflow ui`` shows it (Source, User, Git Commit) and as the ``cg.*`` tags say, on
every kind of run: a multirun's parent and jobs, a sweep's parent and trials; and a sweep parent's params
(what defines its study). Each command runs as a user runs it: a fresh interpreter, a scratch store."""
from __future__ import annotations

import os
import pwd
import subprocess

from cg.tracking.liveness import died
from cg.tracking.machine import machine_tags
from tests.cli import ROOT, User

SPEC = """\
n_trials: 3
sampler: {name: random, seed: 0}
pruner: {name: none}
params:
  loss.temperature: {type: float, low: 0.01, high: 1.0, log: true}
  sampling.k: {type: int, low: 2, high: 16, step: 2}
  edges: {type: categorical, choices: [paper, binary]}
overrides: [train.epochs=2, train.eval_every=1, train.progress=false, train.tsne=false]
"""


def checkout_commit() -> str | None:
    """``git rev-parse HEAD`` where the commands run; None outside a git checkout (documented: no commit tag)."""
    done = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True)
    return done.stdout.strip() if done.returncode == 0 else None


def assert_provenance(tags: dict[str, str], source: str) -> None:
    commit = checkout_commit()
    assert (tags["mlflow.source.name"], tags["mlflow.source.type"]) == (source, "LOCAL")
    assert tags["mlflow.user"] == pwd.getpwuid(os.getuid()).pw_name  # the plain shell sets no USER or LOGNAME
    assert tags.get("mlflow.source.git.commit") == commit
    assert tags["cg.commit"].removesuffix("-dirty") == (commit or "unknown")
    machine = {k: v for k, v in machine_tags().items() if k != "cg.machine.threads"}
    assert {k: tags[k] for k in machine} == machine


def test_a_multirun_parent_and_its_jobs_say_where_they_came_from(real_data, tmp_path):
    user = User(tmp_path)
    args = "-m sampling.k=5,6 train.epochs=2 train.progress=false train.tsne=false"
    user.run(f"python -m cg.run {args}")
    (parent,) = user.runs("name like 'multirun%'")
    tags = user.tags(parent["run_uuid"])
    assert parent["status"] == "FINISHED" and tags["cg.role"] == "parent"
    assert tags["cg.command"] == f"python -m cg.run {args}" and tags["cg.process"]
    assert_provenance(tags, "cg.run")
    jobs = user.runs("name not like 'multirun%'")
    assert sorted((user.params(j["run_uuid"])["sampling.k"], j["status"]) for j in jobs) == [("5", "FINISHED"),
                                                                                               ("6", "FINISHED")]
    for job in jobs:
        job_tags = user.tags(job["run_uuid"])
        assert job_tags["mlflow.parentRunId"] == parent["run_uuid"] and job_tags["cg.commit"] == tags["cg.commit"]
        assert_provenance(job_tags, "cg.run")


def test_a_sweep_parent_logs_its_study_and_where_it_came_from(real_data, tmp_path):
    user = User(tmp_path)
    spec = tmp_path / "tiny.yaml"
    spec.write_text(SPEC)
    line = f"python -m cg.sweep {spec} --n-trials 1 train.lr=0.003"
    user.run(line)
    (parent,) = user.runs("name = 'sweep tiny'")
    assert user.params(parent["run_uuid"]) == {
        "study": "tiny", "objective": "best_val_mAP", "direction": "maximize", "n_trials": "3",
        "sampler.name": "random", "sampler.seed": "0", "pruner.name": "none",
        "space.loss.temperature": "float[0.01,1] log", "space.sampling.k": "int[2,16] step 2",
        "space.edges": "categorical[paper,binary]", "fixed.train.epochs": "2", "fixed.train.eval_every": "1",
        "fixed.train.progress": "false", "fixed.train.tsne": "false", "fixed.train.lr": "0.003"}
    tags = user.tags(parent["run_uuid"])
    assert parent["status"] == "FINISHED" and tags["cg.role"] == "sweep" and tags["sweep.study"] == "tiny"
    assert tags["cg.command"] == line
    assert died(tags["cg.process"])  # the worker that last started a trial: the finished command, gone now
    assert_provenance(tags, "cg.sweep")
    (trial,) = user.runs("name = 'tiny#0'")
    trial_tags = user.tags(trial["run_uuid"])
    assert trial_tags["mlflow.parentRunId"] == parent["run_uuid"] and trial_tags["cg.role"] == "trial"
    assert_provenance(trial_tags, "cg.sweep")
    # the best trial's values and counts, as before
    assert tags["sweep.best_trial"] == "0" and tags["sweep.best.edges"] == user.params(trial["run_uuid"])["edges"]
    best = user.metric(trial["run_uuid"], "best_val_mAP")
    assert user.metric(parent["run_uuid"], "best_val_mAP") == best and user.metric(parent["run_uuid"], "n_complete") == 1


def test_a_run_started_in_another_checkout_names_the_commit_of_the_code_it_ran(real_data, tmp_path):
    user, elsewhere = User(tmp_path), tmp_path / "their_project"
    git = ["git", "-c", "user.name=u", "-c", "user.email=u@example.org", "-C", str(elsewhere)]
    elsewhere.mkdir()
    subprocess.run([*git, "init", "-q"], check=True)
    subprocess.run([*git, "commit", "-q", "--allow-empty", "-m", "theirs"], check=True)
    user.run("python -m cg.run method=zero_shot", cwd=elsewhere)  # PYTHONPATH names this checkout
    (run,) = user.runs()
    assert_provenance(user.tags(run["run_uuid"]), "cg.run")
