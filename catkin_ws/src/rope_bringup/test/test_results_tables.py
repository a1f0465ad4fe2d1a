"""The READMEs' headline tables are what the committed records say (results_tables --check), and a
table is made from the records, not copied: a changed record changes it."""

import json

import pytest

from rope_bringup import results_tables

pytestmark = pytest.mark.unit  # no catkin build needed (conftest.py)


def test_every_readme_table_matches_the_records():
    assert results_tables.main(["--check"]) == 0
    blocks = sum(
        len(results_tables.BLOCK.findall(path.read_text())) for path in results_tables.readmes()
    )
    assert blocks >= 3


def test_the_experiment_table_follows_its_record(tmp_path, monkeypatch):
    folder = tmp_path / "results" / "run"
    folder.mkdir(parents=True)
    record = {
        "mppi": {
            "trials": 2,
            "mean_L0_m": 0.1,
            "mean_L60_m": 0.0123,
            "share_L60_below_2cm": 0.5,
            "mean_planning_time_s": 1.5,
            "mean_median_estimate_error_m": 0.02,
            "outcomes": {"REACHED": 1, "STOPPED": 1},
        }
    }
    (folder / "results.json").write_text(json.dumps(record))
    monkeypatch.setattr(results_tables, "ROOT", tmp_path)
    table = results_tables.experiment_table("run")
    assert "| MPPI | 2 | 10.0 cm | 1.23 cm | 50 % | 1 of 2 | 1.50 | 2.00 cm |" in table


def test_an_unknown_table_name_is_refused():
    with pytest.raises(KeyError, match="results_tables:nothing: no such table"):
        results_tables.filled("<!-- results_tables:nothing -->\n<!-- /results_tables -->")


def test_the_fresh_perception_table_follows_its_records(tmp_path, monkeypatch):
    folder = tmp_path / "results" / "perception"
    folder.mkdir(parents=True)
    for name, _ in results_tables.FRESH_MODELS:
        for split in ("fresh", "real"):
            rms = 0.0123 if (name, split) == ("perception_cpu", "real") else 0.05
            record = {
                "images": 3,
                "rms_m": rms,
                "by_crossings": [
                    {"crossings": "0", "images": 2, "rms_m": 0.01},
                    {"crossings": "3+", "images": 1, "rms_m": 0.2},
                ],
            }
            (folder / f"fresh_{name}_{split}.json").write_text(json.dumps(record))
    monkeypatch.setattr(results_tables, "ROOT", tmp_path)
    table = results_tables.perception_fresh_table()
    assert (
        "| `perception_cpu.pt` (dense) | real, seed 7102 | 3 | **12.3 mm** | 10.0 mm (2) | - | - "
        "| 200.0 mm (1) |" in table
    )
    assert table.count("\n") == 2 + 2 * len(results_tables.FRESH_MODELS)
