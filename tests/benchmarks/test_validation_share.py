import json

from benchmarks import validation_share


def test_the_validation_share_study_scores_every_protocol_log_and_share(tmp_path, every_file_has_provenance):
    argv = ["--seeds", "2", "--pairs", "4", "--memory", "6", "--generations", "2", "--shares", "0", "0.5"]
    validation_share.main([*argv, "--out", str(tmp_path)])
    results = json.loads((tmp_path / "validation_share.json").read_text())
    keys = {(r["protocol"], r["log"], r["share"], r["seed"]) for r in results["runs"]}
    assert len(keys) == len(results["runs"]) == 2 * 2 * 2 * 2
    assert all(r["error"] > 0 and r["relative"] == r["error"] / r["persistence"] for r in results["runs"])
    assert "| offline | 24_sonars | 0.5 |" in (tmp_path / "validation_share.md").read_text()
    every_file_has_provenance(tmp_path)
