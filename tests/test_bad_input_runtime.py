"""Bad input that once got past ``validate`` or was found only at run time: weights, targets, paths, files, Ctrl-C.

Each input gives exit code 2 and one line (no traceback, no progress bar before it), ``validate``
and ``run`` give the same line where both read it, and nothing is left behind: no run directory,
no ``--out`` folder. Tiny specs (a 160x100 camera, ``library_size: 0`` with ``target_files``)
keep each case fast; a few cases run the console script in a subprocess (what a library prints on
file descriptor 2, and Ctrl-C, are only seen there).
"""

from __future__ import annotations

import json
import pickle
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

MANIPIPE = str(Path(sys.executable).with_name("manipipe"))
SHIPPED = Path(__file__).resolve().parents[1] / "plugins" / "perception" / "learned" / "weights" / "rope.ckpt"

ROPE = """\
name: rope
seed: 1
simulator: {plugin: mujoco}
perception: {plugin: threshold}
representation: {plugin: grid_path}
policy: {plugin: random}
release: {plugin: projection}
task:
  plugin: rope_reshape
  params:
    library_size: 0
    target_files: [line.json]
    scene: {camera: {width: 160, height: 100}}
evaluate: {scenarios: 1, max_steps: 1, milestones: [1], figures: 0}
"""

TRAIN = """\
name: tr
seed: 1
simulator: {plugin: mujoco}
perception: {plugin: proximity}
representation: {plugin: phase_tuple}
policy: {plugin: q_learning}
release: {plugin: bin}
planner: {plugin: ik}
task: {plugin: conveyor_pick_place}
train: {demonstrations: 2, autonomous: 2, demonstrator: random, change_target_every: 3, threshold_start: 1.0,
        threshold_end: 1.0, threshold_step: 0.0}
evaluate: {scenarios: 1, max_steps: 2, milestones: [2], figures: 0}
"""

RECIPE = "kind: segmentation\ndataset: frames\ninput_size: [64, 40]\nwidths: [4, 8]\nsteps: 4000\nbatch_size: 2\n" \
         "held_out_every: 2\ncheckpoint_every: 1\nlog_every: 1\nthreads: 1\n"


def _rope_spec(folder: Path, text: str = ROPE) -> Path:
    """``folder/spec.yaml`` and the 0.5 m straight target beside it (inside the table top)."""
    (folder / "line.json").write_text(json.dumps({"points": [[-0.25 + 0.05 * i, 0.0] for i in range(11)]}))
    spec = folder / "spec.yaml"
    spec.write_text(text)
    return spec


def _one_line(code: int, err: str) -> str:
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and "Traceback" not in err, (code, err)
    return lines[0]


def _both(cli, spec: Path, out: Path, *extra: str) -> list[str]:
    """The one line of ``validate`` and of ``run`` (asserting exit code 2, one line each and no run directory)."""
    answers = []
    for command in (("validate", str(spec), *extra), ("run", str(spec), *extra, "--out", str(out))):
        code, _, err = cli(*command)
        answers.append(_one_line(code, err).removeprefix("manipipe: error: "))
    assert not out.exists(), "a refused run leaves no directory"
    return answers


def _subprocess(*args: str, cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run([MANIPIPE, *args], capture_output=True, text=True, cwd=cwd, timeout=timeout, check=False)


# -- 1. weights files are checked by validate, at perception.params.weights ---------------------------------------

def _bad_weights(kind: str, folder: Path) -> str:
    """A weights path of ``kind`` (made in ``folder`` where it is a file), as the spec names it."""
    import torch

    if kind == "missing":
        return "missing.ckpt"
    if kind == "directory":
        (folder / "wdir").mkdir()
        return "wdir"
    if kind == "dev_zero":
        return "/dev/zero"
    path = folder / f"{kind}.ckpt"
    if kind == "text":
        path.write_text("these are not weights\n")
    elif kind == "empty":
        path.write_bytes(b"")
    elif kind == "truncated":
        data = SHIPPED.read_bytes()
        path.write_bytes(data[: len(data) // 2])
    elif kind == "foreign_torch":
        torch.save({"x": torch.zeros(3)}, path)
    elif kind == "pickle":
        path.write_bytes(pickle.dumps({"kind": "rope", "state": [1, 2, 3]}))
    elif kind == "training_checkpoint":
        from manipipe.core.checkpoints import write_checkpoint

        write_checkpoint(path, {"recipe": {"kind": "rope"}, "step": 3})
    return path.name


WEIGHTS = [("missing", "no weights file here"), ("text", "not a weights file: not a torch file"),
           ("truncated", "the weights file is truncated or corrupt"),
           ("foreign_torch", "a torch file of another program"), ("pickle", "not a weights file: not a torch file"),
           ("empty", "the weights file is empty"), ("directory", "a directory, not a weights file"),
           ("dev_zero", "not a regular file"), ("training_checkpoint", "e.g. a training checkpoint")]


@pytest.mark.parametrize(("kind", "expected"), WEIGHTS, ids=[k for k, _ in WEIGHTS])
def test_bad_weights_are_refused_by_validate_and_run_alike(cli, problem_line, tmp_path, kind, expected):
    name = _bad_weights(kind, tmp_path)
    spec = _rope_spec(tmp_path, ROPE.replace("{plugin: threshold}",
                                             f"{{plugin: dlo_segmentation, params: {{weights: {name}}}}}"))
    answers = _both(cli, spec, tmp_path / "out")
    assert answers[0] == answers[1]
    match = re.match(problem_line, answers[0])
    assert match and match["field"] == "perception.params.weights" and match["line"] == "4", answers[0]
    assert expected in answers[0] and "training checkpoint" not in answers[0].replace("e.g. a training", ""), answers
    if not name.startswith("/"):
        assert str(tmp_path / name) in answers[0], "a relative path starts from the spec's folder"


@pytest.mark.parametrize(("perception", "field"), [
    ("{plugin: dlo_endpoints, params: {weights: bad.ckpt}}", "perception.params.weights"),
    ("{plugin: ariadne, params: {mask: learned, segmentation: {weights: bad.ckpt}}}",
     "perception.params.segmentation.weights"),
    ("{plugin: ariadne, params: {endpoints: detector, detector: {weights: bad.ckpt}}}",
     "perception.params.detector.weights"),
])
def test_every_weights_field_is_checked(cli, problem_line, tmp_path, perception, field):
    (tmp_path / "bad.ckpt").write_text("no")
    spec = _rope_spec(tmp_path, ROPE.replace("{plugin: threshold}", perception))
    code, _, err = cli("validate", str(spec))
    match = re.match(problem_line, _one_line(code, err))
    assert match and match["field"] == field and "not a weights file" in match["message"], err


def test_good_weights_resolve_from_the_spec_folder(cli, tmp_path, monkeypatch):
    folder = tmp_path / "specs"
    folder.mkdir()
    (folder / "mine.ckpt").write_bytes(SHIPPED.read_bytes())
    spec = _rope_spec(folder, ROPE.replace("{plugin: threshold}", "{plugin: dlo_segmentation, params: "
                                                                    "{weights: mine.ckpt}}"))
    monkeypatch.chdir(tmp_path)  # not the spec's folder
    code, out, err = cli("validate", str(spec))
    assert code == 0 and "ok (rope" in out, err
    from manipipe.core.spec import load_spec

    assert load_spec(spec).configs["perception"].weights == str(folder / "mine.ckpt")


# -- 2. targets: off the table, blank, a damaged JPEG; what only a run finds leaves nothing -----------------------

def test_a_target_path_off_the_table_is_refused_at_the_field(cli, problem_line, tmp_path):
    spec = _rope_spec(tmp_path)
    (tmp_path / "off.json").write_text(json.dumps({"points": [[2.0 + 0.05 * i, 0.0] for i in range(11)]}))
    answers = _both(cli, spec, tmp_path / "out", "-o", "task.params.target_files=[line.json, off.json]")
    assert answers[0] == answers[1]
    match = re.match(problem_line, answers[0])
    assert match and match["field"] == "task.params.target_files[1]", answers[0]
    assert "leaves the table top x -0.600..0.600" in answers[0]


def test_a_blank_target_image_is_refused_at_the_field(cli, problem_line, tmp_path):
    import cv2

    spec = _rope_spec(tmp_path, ROPE.replace("target_files: [line.json]", "target_images: [white.png]"))
    cv2.imwrite(str(tmp_path / "white.png"), np.full((100, 160, 3), 255, np.uint8))
    answers = _both(cli, spec, tmp_path / "out")
    assert answers[0] == answers[1]
    match = re.match(problem_line, answers[0])
    assert match and match["field"] == "task.params.target_images[0]" and match["line"] == "12", answers[0]
    assert "the target image is blank" in answers[0]


@pytest.mark.parametrize("ending", [b"", b"\xff\xd9"], ids=["cut", "garbage_then_end_marker"])
def test_a_damaged_jpeg_is_one_line_with_nothing_from_libjpeg(tmp_path, ending):
    import cv2

    image = np.zeros((100, 160, 3), np.uint8)
    cv2.line(image, (20, 50), (140, 50), (255, 255, 255), 3)
    encoded = bytes(cv2.imencode(".jpg", image)[1])
    (tmp_path / "bad.jpg").write_bytes(encoded[:300] + b"garbage" * 50 + ending)
    spec = _rope_spec(tmp_path, ROPE.replace("target_files: [line.json]", "target_images: [bad.jpg]"))
    answers = []
    for command in (("validate", str(spec)), ("run", str(spec), "--out", "out")):
        done = _subprocess(*command, cwd=tmp_path)
        line = _one_line(done.returncode, done.stderr)
        assert "Premature end" not in done.stderr and "task.params.target_images[0]" in line, done.stderr
        answers.append(line)
    assert answers[0] == answers[1] and not (tmp_path / "out").exists()


def test_bad_input_found_only_by_the_run_leaves_no_directory(cli, tmp_path):
    import cv2

    image = np.full((100, 160, 3), 200, np.uint8)
    image[0, 0] = 0  # contrast, but no rope the perception can find
    cv2.imwrite(str(tmp_path / "dot.png"), image)
    spec = _rope_spec(tmp_path, ROPE.replace("target_files: [line.json]", "target_images: [dot.png]"))
    code, _, err = cli("validate", str(spec))
    assert code == 0, err  # only perceiving it tells
    code, _, err = cli("run", str(spec), "--out", str(tmp_path / "out" / "below"))
    line = _one_line(code, err)
    assert "dot.png: no rope found" in line, line
    assert not (tmp_path / "out").exists(), "neither the run directory nor the folders made for it are left"


# -- 3. output paths are checked before any work --------------------------------------------------------------------

@pytest.mark.parametrize("where", ["a_file", "a_file/below", "/proc"])
def test_a_demonstrations_folder_that_cannot_take_the_recording(cli, tmp_path, monkeypatch, where):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "a_file").write_text("")
    spec = tmp_path / "train.yaml"
    spec.write_text(TRAIN)
    started = time.perf_counter()
    code, _, err = cli("run", str(spec), "--out", "out", "--demonstrations", where)
    line = _one_line(code, err)
    assert line.startswith(f"manipipe: error: --demonstrations {where}: cannot write the demonstrations recording")
    assert not (tmp_path / "out").exists()
    assert time.perf_counter() - started < 60


@pytest.mark.parametrize("where", ["a_file", "/proc"])
@pytest.mark.parametrize("command", ["perception-data", "perception-train"])
def test_an_out_that_cannot_take_a_dataset_or_training(cli, tmp_path, monkeypatch, command, where):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "a_file").write_text("")
    source = tmp_path / "input.yaml"
    source.write_text("frames: 2\nsimulators: [mujoco]\n" if command == "perception-data" else RECIPE)
    code, _, err = cli(command, str(source), "--out", where)
    line = _one_line(code, err)
    assert line.startswith(f"manipipe: error: --out {where}: cannot write the "), line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file", "input.yaml"]


def test_perception_train_resume_without_a_checkpoint_is_refused(cli, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "recipe.yaml").write_text(RECIPE)
    code, _, err = cli("perception-train", "recipe.yaml", "--out", "new", "--resume")
    line = _one_line(code, err)
    assert line.startswith("manipipe: error: --out new: --resume, but there is no checkpoint there"), line
    assert not (tmp_path / "new").exists()


# -- 4. damaged files in our words ---------------------------------------------------------------------------------

def test_a_truncated_checkpoint_and_a_foreign_recording(cli, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    spec = tmp_path / "train.yaml"
    spec.write_text(TRAIN)
    code, _, err = cli("run", str(spec), "--out", "out")
    assert code == 0, err
    [run_dir] = (tmp_path / "out").iterdir()
    checkpoint = run_dir / "checkpoints" / "training.ckpt"
    checkpoint.write_bytes(checkpoint.read_bytes()[: checkpoint.stat().st_size // 2])
    code, _, err = cli("run", str(spec), "--resume", str(run_dir))
    line = _one_line(code, err)
    assert "training.ckpt: not a training checkpoint: the file is truncated or corrupt" in line, line
    assert "delete it to start the run again from transition 0" in line and "Invalid argument" not in line

    from manipipe.core.demonstrations import demonstration_path
    from manipipe.core.spec import load_spec

    folder = tmp_path / "demos"
    folder.mkdir()
    recording = demonstration_path(folder, load_spec(spec).spec.model_dump(mode="json"))
    for content in (b"plain text\n", pickle.dumps({"episodes": []})):
        recording.write_bytes(content)
        code, _, err = cli("run", str(spec), "--out", "fresh", "--demonstrations", str(folder))
        line = _one_line(code, err)
        assert "not a demonstrations recording" in line and "training checkpoint" not in line, line
        assert not (tmp_path / "fresh").exists(), "the refused run leaves no directory"


# -- 5. Ctrl-C says what is kept and how to continue ----------------------------------------------------------------

def test_ctrl_c_in_a_run_says_what_is_kept(tmp_path, interrupt_manipipe):
    spec = _rope_spec(tmp_path, ROPE.replace("scenarios: 1", "scenarios: 3"))
    done = interrupt_manipipe(["run", str(spec), "--out", "out"], cwd=tmp_path,
                              ready=lambda: any((tmp_path / "out").glob("*/metrics.jsonl")))  # the pipeline is built
    assert done.returncode == 130, done.stderr
    [run_dir] = (tmp_path / "out").iterdir()
    last = done.stderr.strip().splitlines()[-1]
    assert f"continue with: manipipe run {spec} --resume {run_dir.relative_to(tmp_path)}" in last, last
    if (run_dir / "checkpoints" / "evaluation.json").exists():
        assert "finished evaluation episode" in last, last
    else:
        assert "nothing is kept" in last and "starts from transition 0" in last, last
        assert "the last checkpoint" not in last


@pytest.fixture(scope="module")
def frames(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two tiny self-labelled frames (``perception-data``) in a folder with the training recipe beside them."""
    from manipipe.core.cli import main

    folder = tmp_path_factory.mktemp("perception")
    (folder / "data.yaml").write_text("frames: 2\nsimulators: [mujoco]\nscene: {camera: {width: 96, height: 60}}\n"
                                      "randomise: {appearances: [plain], shadows: 0.0, drops: [0, 0]}\n")
    assert main(["perception-data", str(folder / "data.yaml"), "--out", str(folder / "frames")]) == 0
    (folder / "recipe.yaml").write_text(RECIPE)
    return folder


def test_ctrl_c_in_perception_train_prints_the_resume_command(frames, interrupt_manipipe):
    out = frames / "run"
    done = interrupt_manipipe(["perception-train", "recipe.yaml", "--out", "run"], cwd=frames,
                              ready=lambda: (out / "checkpoints" / "training.ckpt").exists())
    assert done.returncode == 130, done.stderr
    last = done.stderr.strip().splitlines()[-1]
    assert re.search(r"interrupted; the checkpoint of step \d+ is kept; continue with: manipipe perception-train "
                     r"recipe\.yaml --out run --resume$", last), last


def test_ctrl_c_in_perception_data_prints_the_command_that_continues(frames, interrupt_manipipe):
    spec = frames / "more.yaml"
    spec.write_text((frames / "data.yaml").read_text().replace("frames: 2", "frames: 200"))
    done = interrupt_manipipe(["perception-data", "more.yaml", "--out", "more"], cwd=frames,
                              ready=lambda: (frames / "more" / "dataset.json").exists())
    assert done.returncode == 130, done.stderr
    last = done.stderr.strip().splitlines()[-1]
    assert re.search(r"interrupted; \d+ of 200 frames are kept in more; continue with .*: manipipe perception-data "
                     r"more\.yaml --out more$", last), last


# -- 6. help -------------------------------------------------------------------------------------------------------

def test_help_shows_overrides_and_the_default_out(tmp_path):
    top = _subprocess("--help", cwd=tmp_path)
    text = " ".join(top.stdout.split())
    assert top.returncode == 0 and "-o dotted.key=value" in text and "under runs/" in text, top.stdout
    assert "130 interrupted" in text
    for command in ("perception-data", "perception-train"):
        shown = _subprocess(command, "--help", cwd=tmp_path)
        text = " ".join(shown.stdout.split())
        assert shown.returncode == 0 and "-o dotted.key=value set a value of" in text, shown.stdout
