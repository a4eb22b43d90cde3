"""`shapefam bsm fit` / `sample` on a tiny corresponded collection: files, summaries, bad input."""
import json

import numpy as np
import trimesh

from shapefam.cli.main import main


def test_fit_then_sample_writes_model_meshes_and_pictures(tmp_path, capsys):
    coll = tmp_path / "coll"
    assert main(["collection", "make", "chairs", "--n", "4", "--out", str(coll)]) == 0
    run = tmp_path / "run"
    assert main(["correspond", "fit", str(coll), "--out", str(run), "--points", "400", "--template-points", "200",
                 "--iterations", "2", "--groups", "one"]) == 0
    assert (run / "corresponded.npz").is_file()
    model = tmp_path / "bsm"
    assert main(["bsm", "fit", str(run), "--out", str(model), "--epochs", "10", "--pretrain-epochs", "10"]) == 0
    report = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert report["shapes"] == 4 and report["reconstruction_error"] > 0
    history = json.loads((model / "history.json").read_text())
    assert {h["stage"] for h in history} >= {"pretrain D-H1", "joint", "structure E-G"}
    out = tmp_path / "samples"
    assert main(["bsm", "sample", str(model), "-n", "2", "--out", str(out), "--seed", "3"]) == 0
    summary = json.loads((out / "samples.json").read_text())
    assert len(summary["samples"]) == 2
    for s in summary["samples"]:
        mesh = trimesh.load(out / s["mesh"], force="mesh")
        assert len(mesh.faces) == len(np.load(out / s["mesh"].replace(".obj", "_labels.npy")))
        assert all(p["from"].startswith("chairs_") for p in s["parts"])
    assert np.load(out / "points.npy").shape[0] == 2
    assert (out / "samples.png").stat().st_size > 5000


def test_bad_folders_are_refused_with_their_path(tmp_path, capsys):
    assert main(["bsm", "fit", str(tmp_path), "--out", str(tmp_path / "m")]) == 2
    assert "corresponded.npz" in capsys.readouterr().err
    assert main(["bsm", "sample", str(tmp_path), "--out", str(tmp_path / "s")]) == 2
    assert "config.json" in capsys.readouterr().err
