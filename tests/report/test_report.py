"""The report from a tiny MLflow store whose metrics the test chose: every cell is checked by hand."""
from mlflow.tracking import MlflowClient

from cg.report.__main__ import main


def log_run(client, experiment_id, params, metrics, command="python -m cg.run"):
    run = client.create_run(experiment_id, tags={"cg.role": "job", "cg.command": command, "cg.commit": "abc123"})
    for key, value in params.items():
        client.log_param(run.info.run_id, key, value)
    for key, value in metrics.items():
        client.log_metric(run.info.run_id, key, value)
    client.set_terminated(run.info.run_id, "FINISHED")
    return run.info.run_id


def test_report_cells_from_known_runs(tracking_uri, tmp_path):
    client = MlflowClient(tracking_uri)
    exp = client.create_experiment("clipgraphs")
    log_run(client, exp, {"method": "baseline", "encoder": "vit"}, {"test_mAP": 0.5, "test_hit1": 0.25, "test_hit3": 0.5, "test_hit5": 0.75})
    log_run(client, exp, {"method": "baseline", "encoder": "vit"}, {"test_mAP": 0.46, "test_hit1": 0.2, "test_hit3": 0.5, "test_hit5": 0.7})
    common = {"method": "clipgraphs", "arch": "vit", "model": "gcn", "protocol": "unseen", "features": "released_text",
              "loss": "clipgraphs", "edges": "paper", "sampling": "room_anchor", "inference": "nodes",
              "loss.temperature": "0.1", "sampling.k": "10", "selection": "val", "labels": "released",
              "protocol.split.folds": "None"}
    for seed, value in enumerate([0.3, 0.4, 0.5]):
        log_run(client, exp, {**common, "seed": str(seed)}, {"test_mAP": value, "test_hit1": value / 2})
    zero = {"method": "zero_shot", "arch": "vit", "model": "gcn", "protocol": "unseen", "features": "released_text", "seed": "0",
            "protocol.split.folds": "None"}
    log_run(client, exp, zero, {"test_mAP": 0.45})
    failed = client.create_run(exp, tags={"cg.role": "job"})  # an unfinished run is never reported
    client.log_param(failed.info.run_id, "method", "baseline")
    client.log_param(failed.info.run_id, "encoder", "rn50")

    out = tmp_path / "reports"
    main(["--out", str(out), "--tracking-uri", tracking_uri])
    baselines = (out / "baselines.md").read_text()
    vit_row = next(line for line in baselines.splitlines() if line.startswith("| ViT"))
    cells = [c.strip() for c in vit_row.strip("|").split("|")]
    # the newer vit run replaces the older one: mAP 0.46 vs the paper's 0.456
    assert cells[:4] == ["ViT", "0.460", "0.456", "+0.004"]
    assert cells[4:7] == ["0.200", "0.256", "-0.056"]
    rn50_row = next(line for line in baselines.splitlines() if line.startswith("| RN50"))
    assert "| -" in rn50_row and "0.453" in rn50_row
    unseen = (out / "unseen.md").read_text()
    test_map = unseen.split("## Housekeep's split: test mAP\n")[1].split("##")[0]
    rows = {c[0]: c for c in ([x.strip() for x in line.strip().strip("|").split("|")]
                              for line in test_map.splitlines() if line.startswith("| "))}
    assert rows["method"][2] == "ViT-H/14"
    assert rows["zero-shot CLIP"][2] == "0.450"  # one run: its value, no ± 0.000 (n=1)
    assert rows["CLIPGraphs as published (gcn)"][2] == "0.400 ± 0.100 (n=3)"


def test_report_is_byte_identical_when_regenerated(tracking_uri, tmp_path):
    client = MlflowClient(tracking_uri)
    exp = client.create_experiment("clipgraphs")
    log_run(client, exp, {"method": "baseline", "encoder": "glove"}, {"test_mAP": 0.148})
    first, second = tmp_path / "a", tmp_path / "b"
    main(["--out", str(first), "--tracking-uri", tracking_uri])
    main(["--out", str(second), "--tracking-uri", tracking_uri])
    for page in first.iterdir():
        assert page.read_bytes() == (second / page.name).read_bytes()
