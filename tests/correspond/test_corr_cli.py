"""`shapefam correspond fit` on a tiny generated collection: files, report, pictures, bad input."""
import json

import numpy as np

from shapefam.cli.main import main


def test_fit_writes_labels_groups_report_and_pictures(tmp_path, capsys):
    coll = tmp_path / "coll"
    assert main(["collection", "make", "chairs", "--n", "4", "--out", str(coll)]) == 0
    run = tmp_path / "run"
    args = ["correspond", "fit", str(coll), "--out", str(run), "--points", "400", "--template-points", "200",
            "--iterations", "2", "--groups", "fine"]
    assert main(args) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["groups"] >= 1
    groups = json.loads((run / "groups.json").read_text())
    assert len(groups) == 4 and sum(g["exemplar"] for g in groups) == summary["groups"]
    report = json.loads((run / "report.json").read_text())
    assert 0.0 <= report["correspondence"]["at_0.05"] <= 1.0
    assert all(0.0 <= v <= 1.0 for v in report["labelling"].values())
    for g in groups:
        lab = np.load(run / "labels" / f"{g['name']}.npy")
        assert lab.ndim == 1 and lab.min() >= 0
    for png in ("segmentation.png", "matches.png"):
        assert (run / png).stat().st_size > 5000
    # a second run reuses the samples; other sample settings in the same folder are refused
    assert main(args) == 0
    assert main(args[:5] + ["--points", "300"]) == 2
    assert "other settings" in capsys.readouterr().err


def test_fit_refuses_a_folder_that_is_not_a_collection(tmp_path, capsys):
    assert main(["correspond", "fit", str(tmp_path), "--out", str(tmp_path / "run")]) == 2
    assert capsys.readouterr().err.strip()
