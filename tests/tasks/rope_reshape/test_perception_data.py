"""``manipipe perception-data``: self-labelled rope renders from both engines, resumable, one line per bad input."""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from manipipe.plugins.perception.learned.dataset import DloDataset

pytest.importorskip("mujoco")
pytest.importorskip("pybullet")

SMALL = ["-o", "frames=3", "-o", "scene.camera.width=96", "-o", "scene.camera.height=60",
         "-o", "scene.rope.segments=10", "-o", "scene.appearance.texture_size=32", "-o", "scene.settle.max_time=0.5",
         "-o", "randomise.drops=[0,1]", "-o", "randomise.appearances=[hard]"]

Cli = Callable[..., tuple[int, str, str]]


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory, repo: Path) -> Path:
    from manipipe.core.cli import main

    out = tmp_path_factory.mktemp("frames")
    assert main(["perception-data", str(repo / "examples/perception/data.yaml"), "--out", str(out), *SMALL]) == 0
    return out


def test_frames_from_both_engines_with_their_labels(written: Path) -> None:
    frames = DloDataset(written)
    assert len(frames) == 3
    assert [f.meta["engine"] for f in frames] == ["mujoco", "pybullet", "mujoco"]
    for frame in frames:
        assert frame.rgb.shape == (60, 96, 3)
        assert frame.rope.any() and not (frame.rope & ~frame.cables).any()  # the rope is one of the cables
        assert len(frame.path) == 11
        np.testing.assert_allclose(frame.endpoints, frame.path[[0, -1]], atol=1e-3)
        near = [frame.rope[max(0, int(v) - 1):int(v) + 2, max(0, int(u) - 1):int(u) + 2].any() for u, v in frame.path
                if 0 <= u < 96 and 0 <= v < 60]
        assert np.mean(near) > 0.6  # the projected vertices lie on the rope's mask (where nothing hides it)
    assert any(f.meta["appearance"] == "hard" and (f.cables & ~f.rope).any() for f in frames)


def test_the_other_cables_end_points_are_labelled_at_the_ends_of_their_masks(written: Path) -> None:
    frames = [f for f in DloDataset(written) if f.meta["appearance"] == "hard"]
    assert frames and all(f.other_ends is not None for f in frames)
    labelled = 0
    for frame in frames:
        assert frame.other_ends is not None and len(frame.other_ends) % 2 == 0
        others = frame.cables & ~frame.rope
        for u, v in frame.other_ends:
            if 2 <= u < 94 and 2 <= v < 58:
                labelled += 1  # an end lies on its cable's mask (or beside it, where the rope hides it)
                window = (frame.cables if (frame.rope[int(v) - 2:int(v) + 3, int(u) - 2:int(u) + 3]).any()
                          else others)[int(v) - 2:int(v) + 3, int(u) - 2:int(u) + 3]
                assert window.any(), (u, v)
    assert labelled >= 2


def test_frames_written_before_the_other_ends_were_labelled_get_them_without_a_render(
        written: Path, repo: Path, cli: Cli, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import json
    import shutil

    from manipipe.plugins.tasks.rope_reshape import perception_data

    old = tmp_path / "version1"
    shutil.copytree(written, old)
    header = json.loads((old / "dataset.json").read_text())
    (old / "dataset.json").write_text(json.dumps({**header, "version": 1}))
    expected = {}
    for labels in (old / "frames").glob("*.json"):
        data = json.loads(labels.read_text())
        expected[labels.name] = data.pop("other_ends")
        labels.write_text(json.dumps(data))
    assert DloDataset(old)[0].other_ends is None  # a version-1 folder still reads

    def no_render(*args: object, **kwargs: object) -> None:
        raise AssertionError("a frame was rendered")

    monkeypatch.setattr(perception_data, "render_frame", no_render)
    code, out, err = cli("perception-data", str(repo / "examples/perception/data.yaml"), "--out", str(old), *SMALL)
    assert code == 0, err
    assert "0 written now" in out
    assert json.loads((old / "dataset.json").read_text())["version"] == 2
    for name, ends in expected.items():
        assert json.loads((old / "frames" / name).read_text())["other_ends"] == ends, name


def test_an_interrupted_dataset_is_completed_with_the_same_frames(written: Path, repo: Path, cli: Cli,
                                                                 tmp_path: Path) -> None:
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(written, copy)
    before = (copy / "frames" / "000001.png").read_bytes()
    (copy / "frames" / "000001.json").unlink()
    (copy / "frames" / "000001.png").unlink()
    code, out, err = cli("perception-data", str(repo / "examples/perception/data.yaml"), "--out", str(copy), *SMALL)
    assert code == 0, err
    assert "1 written now" in out
    assert (copy / "frames" / "000001.png").read_bytes() == before


def test_frames_rendered_in_two_processes_are_the_same_frames(written: Path, repo: Path, cli: Cli, tmp_path: Path,
                                                              capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "parallel"
    code, stdout, err = cli("perception-data", str(repo / "examples/perception/data.yaml"), "--out", str(out),
                            *SMALL, "--workers", "2")
    assert code == 0, err
    assert "3 written now" in stdout
    for name in sorted(p.name for p in (written / "frames").iterdir()):
        assert (out / "frames" / name).read_bytes() == (written / "frames" / name).read_bytes(), name
    with pytest.raises(SystemExit) as exited:  # argparse's one-line usage error
        cli("perception-data", str(repo / "examples/perception/data.yaml"), "--out", str(out), "--workers", "0")
    err = capsys.readouterr().err
    assert exited.value.code == 2 and err.count("\n") == 1 and "--workers takes a whole number from 1 to 64" in err


def test_another_spec_on_the_same_folder_is_refused(written: Path, repo: Path, cli: Cli) -> None:
    code, _, err = cli("perception-data", str(repo / "examples/perception/data.yaml"), "--out", str(written),
                       *SMALL, "-o", "seed=1")
    assert code == 2
    assert err.strip().count("\n") == 0 and "written from another data spec" in err


def test_a_bad_field_is_one_line_with_file_line_and_field(repo: Path, cli: Cli, tmp_path: Path,
                                                         problem_line: str) -> None:
    spec = tmp_path / "data.yaml"
    spec.write_text("frames: 3\nrandomise:\n  apearances: [hard]\n")
    code, _, err = cli("perception-data", str(spec), "--out", str(tmp_path / "out"))
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and re.match(problem_line, lines[0])
    assert ":3:" in lines[0] and "randomise.apearances" in lines[0] and "appearances" in lines[0]
    assert not (tmp_path / "out").exists()
