"""MLflow's telemetry is off in cg processes, and several cg processes write to one tracking server at once."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from mlflow.tracking import MlflowClient

from tests.cli import ROOT, User

PROBE = ("import mlflow.telemetry.client as client, mlflow.telemetry.utils as utils; "
         "print(client.get_telemetry_client() is None, utils._is_ci_env_or_testing())")

# one writer: a run written through the project's Tracker, one request per call (no batching)
WRITER = """
import sys
from cg.tracking.mlflow_run import Tracker
from cg.tracking.store import open_store
import mlflow.telemetry.client

assert mlflow.telemetry.client.get_telemetry_client() is None
url, name, rounds = sys.argv[1], sys.argv[2], int(sys.argv[3])
client, experiment = open_store(url, "writers")
tracker = Tracker(client, client.create_run(experiment, run_name=name).info.run_id)
tracker.FLUSH_SECONDS = 0
for step in range(rounds):
    tracker.log_metrics({f"m{i}": step * i for i in range(5)}, step)
    tracker.log_params({f"p{step}": step})
    tracker.set_tags({"last_step": step})
tracker.log_text("done\\n", "done.txt")
client.set_terminated(tracker.run_id)
"""


def test_mlflow_telemetry_is_off_in_a_cg_process(tmp_path):
    """A user's shell is no CI: there, importing mlflow alone turns telemetry on; importing cg first, as every
    ``python -m cg.*`` does, turns it off (and the variable goes on to the jobs a command starts)."""
    user = User(tmp_path)
    assert user.run(f'python -c "{PROBE}"').stdout.split() == ["False", "False"]
    assert user.run(f'python -c "import cg; {PROBE}"').stdout.split() == ["True", "False"]
    assert user.run('python -c "import cg.run, os; print(os.environ[\'MLFLOW_DISABLE_TELEMETRY\'])"').stdout.strip() == "true"


def test_several_processes_write_to_one_server_at_once(file_server, tmp_path):
    env, rounds = {**User(tmp_path).env(), "MLFLOW_TRACKING_URI": file_server}, 25
    writers = [subprocess.Popen([sys.executable, "-c", WRITER, file_server, f"writer{i}", str(rounds)], cwd=ROOT,
                                env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
               for i in range(4)]
    outputs = [writer.communicate(timeout=600)[0] for writer in writers]
    assert [w.returncode for w in writers] == [0] * 4, "\n".join(outputs)

    client = MlflowClient(file_server)
    runs = client.search_runs([client.get_experiment_by_name("writers").experiment_id])
    assert sorted(r.info.run_name for r in runs) == [f"writer{i}" for i in range(4)]
    for run in runs:
        assert run.info.status == "FINISHED" and run.data.tags["last_step"] == str(rounds - 1)
        assert len(run.data.params) == rounds and run.data.metrics["m3"] == 3 * (rounds - 1)
        history = sorted(client.get_metric_history(run.info.run_id, "m1"), key=lambda m: m.step)
        assert [m.value for m in history] == list(range(rounds))
        assert [f.path for f in client.list_artifacts(run.info.run_id)] == ["done.txt"]


def test_a_password_in_the_tracking_uri_stays_out_of_every_tag_param_and_artifact(file_server, tmp_path):
    """A store's readers are not all its writers: a multirun given ``tracking.uri`` with a password keeps it out
    of what it records (the parent's and the job's commands and names, the failed job's line, params, config
    and Hydra files) and of the lines it prints itself; the server ignores the credentials, so the runs land."""
    user = User(tmp_path)
    uri = file_server.replace("http://", "http://me:s3cret@")
    done = user.run(f"python -m cg.run -m sampling=object_anchor,room_anchor sampling.k=20 train.epochs=3 "
                    f"train.progress=false train.tsne=false tracking.uri={uri} tracking.experiment=masked "
                    f"hydra.sweep.dir={tmp_path / 'multirun'}", expect=2)  # object_anchor has too few negatives
    # our own lines (the failed job's, the finished job's); Hydra's and MLflow's echo what the user typed
    ours = [line for line in (done.stdout + done.stderr).splitlines() if line.startswith("error: ") or "mlflow ui" in line]
    assert len(ours) == 2 and all(":***@" in line and "s3cret" not in line for line in ours), ours

    client = MlflowClient(file_server)
    runs = client.search_runs([client.get_experiment_by_name("masked").experiment_id])
    assert sorted(r.data.tags["cg.role"] for r in runs) == ["job", "parent"]
    for run in runs:
        assert ":***@" in run.data.tags["cg.command"]  # a job's overrides come escaped by Hydra: me\\:***@
        recorded = [run.info.run_name, *run.data.tags.values(), *run.data.params.values()]
        assert not [value for value in recorded if "s3cret" in value]
        folder = Path(client.download_artifacts(run.info.run_id, "", str(tmp_path / run.info.run_id)))
        files = {path.relative_to(folder).as_posix(): path for path in folder.rglob("*") if path.is_file()}
        if run.data.tags["cg.role"] == "job":
            assert {"config.yaml", "hydra/overrides.yaml", "hydra/config.yaml"} <= set(files)
            assert ":***@" in files["hydra/overrides.yaml"].read_text()
        else:
            assert ":***@" in run.data.tags["cg.failed_job.0"]
        assert not [name for name, path in files.items() if b"s3cret" in path.read_bytes()]
