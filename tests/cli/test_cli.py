"""The `shapefam` command: help everywhere, one-line errors, and the foundation sub-commands."""
import json
import subprocess
import sys

import numpy as np
import pytest
import trimesh

from shapefam.cli.demo import example_mesh_path
from shapefam.cli.main import COMMANDS, build_parser, main


def run_cli(*args):
    """Run the CLI in a subprocess, as a user would, and return (code, stdout, stderr)."""
    p = subprocess.run([sys.executable, "-m", "shapefam.cli.main", *args], capture_output=True,
                       text=True, timeout=300)
    return p.returncode, p.stdout, p.stderr


def test_every_registered_command_has_help(capsys):
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert set(sub.choices) == set(COMMANDS)  # every registered module is importable
    for name in sub.choices:
        with pytest.raises(SystemExit) as e:
            main([name, "--help"])
        assert e.value.code == 0
        assert "usage: shapefam" in capsys.readouterr().out


def test_info_json_of_bundled_example(capsys):
    assert main(["info", str(example_mesh_path()), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["kind"] == "mesh" and info["faces"] == len(trimesh.load(example_mesh_path()).faces)
    assert info["watertight"] is True and info["components"] == 3


def test_bad_file_is_one_line_error_with_nonzero_exit(tmp_path):
    bad = tmp_path / "broken.off"
    bad.write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n")  # truncated: a vertex and the face are missing
    code, out, err = run_cli("info", str(bad))
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "broken.off" in lines[0] and "Traceback" not in err
    code, _, err = run_cli("--debug", "info", str(bad))
    assert code != 0 and "Traceback" in err


def test_unknown_extension_and_missing_file(tmp_path):
    (tmp_path / "a.xyz").write_text("1 2 3\n")
    code, _, err = run_cli("info", str(tmp_path / "a.xyz"))
    assert code == 2 and "a.xyz" in err
    code, _, err = run_cli("info", str(tmp_path / "nope.off"))
    assert code != 0 and "nope.off" in err and len(err.strip().splitlines()) == 1


def test_convert_colours_faces_by_labels(tmp_path):
    box = trimesh.creation.box()
    src = tmp_path / "box.off"
    box.export(src)
    seg = tmp_path / "box.seg"
    seg.write_text("\n".join(str(i % 2) for i in range(len(box.faces))) + "\n")
    out = tmp_path / "box.ply"
    assert main(["convert", str(src), str(out), "--seg", str(seg)]) == 0
    back = trimesh.load(out, process=False)
    assert len(back.faces) == 12
    colors = back.visual.face_colors[:, :3]
    assert len(np.unique(colors, axis=0)) == 2
    assert main(["convert", str(src), str(out)]) == 2  # exists, no --force


def test_render_writes_every_kind(tmp_path):
    out = tmp_path / "r"
    assert main(["render", str(example_mesh_path()), "--out", str(out), "--size", "64",
                 "--views", "2"]) == 0
    files = sorted(p.name for p in out.iterdir())
    assert len(files) == 8
    for kind in ("shaded", "depth", "normal", "lines"):
        assert sum(kind in f for f in files) == 2


def test_demo_writes_a_page_with_sketch_suggestions_and_renders(tmp_path):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--size", "96"]) == 0
    page = (out / "index.html").read_text()
    for heading in ("Sketch → containers", "Sketch → jewelry", "Sketch → trees", "Line drawings",
                    "Local views", "Learned point descriptors", "Segmentation and scans", "CRF deformation model"):
        assert heading in page
    images = [p for p in out.rglob("*.png")]
    assert len(images) >= 9 + 13  # 9 sketch rows, 3 views x 4 kinds, local views
    for src in __import__("re").findall(r"src='([^']+)'", page):
        assert (out / src).is_file(), src
