"""The command line: train a segmenter on a labelled collection, label a mesh, match a scan."""
from __future__ import annotations

import json

import numpy as np


def test_segmenter_segment_and_match_scan_commands(tmp_path, capsys):
    from shapefam.cli.main import main
    from shapefam.io import read_seg

    coll = tmp_path / "coll"
    assert main(["collection", "make", "tables", "--n", "3", "--seed", "5", "--out", str(coll), "--scans",
                 "--scan-resolution", "40"]) == 0
    capsys.readouterr()
    seg = tmp_path / "seg.npz"
    assert main(["descriptors", "segmenter", str(coll), "--descriptor", "hand-crafted", "--points", "64",
                 "--rounds", "20", "--out", str(seg)]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["shapes"] == 3 and info["descriptor"] == "hand-crafted:chairs"
    mesh = sorted((coll / "meshes").iterdir())[0]
    out, png = tmp_path / "labels.seg", tmp_path / "labels.png"
    assert main(["descriptors", "segment", str(mesh), "--segmenter", str(seg), "--points", "64",
                 "--out", str(out), "--picture", str(png)]) == 0
    summary = json.loads(capsys.readouterr().out)
    labels = read_seg(out)
    assert len(labels) == summary["faces"] and sum(summary["faces_per_label"].values()) == len(labels)
    assert png.stat().st_size > 1000

    scan = sorted((coll / "scans").glob("*.ply"))[0]
    match_png, matches = tmp_path / "scan.png", tmp_path / "scan.npz"
    assert main(["descriptors", "match-scan", str(scan), str(mesh), "--model", "chairs", "--queries", "12",
                 "--points", "16", "--out", str(match_png), "--matches", str(matches)]) == 0
    with np.load(matches) as z:
        assert z["scan_points"].shape == (12, 3) and z["mesh_points"].shape == (16, 3)
        assert z["match"].min() >= 0 and z["match"].max() < 12
    assert match_png.stat().st_size > 1000

    # a segmenter file that does not say what described its points is refused by field
    from shapefam.descriptors.segment import load_segmenter

    s = load_segmenter(seg)
    s.descriptor = None
    s.save(tmp_path / "anon.npz")
    assert main(["descriptors", "segment", str(mesh), "--segmenter", str(tmp_path / "anon.npz"),
                 "--out", str(tmp_path / "x.seg")]) != 0
    assert "descriptor" in capsys.readouterr().err
