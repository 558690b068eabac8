from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest

from manipipe.core.errors import InvalidInputError
from manipipe.plugins.tasks.rope_reshape.dlo import (
    SHAPE_FAMILIES,
    SHAPES,
    TargetShape,
    load_target_file,
    make_shape,
    path_length,
    shape_names,
    target_library,
)

WORKSPACE = (0.3, 0.9, -0.3, 0.3)
ROPE = 0.6

REQUIRED = [
    "straight", "gentle_arc", "strong_arc", "semicircle", "c_shape", "s_curve", "double_s", "u_shape",
    "v_shape", "l_shape", "j_shape", "hook", "w_shape", "m_shape", "n_shape", "z_shape", "zigzag_3",
    "zigzag_4", "zigzag_5", "sine_1", "sine_1_5", "sine_2", "sine_2_5", "omega", "step", "open_loop",
    "spiral", "question_mark",
]  # fmt: skip


def _orient(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    """Sign of the turn a -> b -> c; 0 for (numerically) collinear points."""
    cross = float((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))
    return 0.0 if abs(cross) <= 1e-12 else cross


def self_crosses(points: np.ndarray) -> bool:
    n = len(points)
    for i in range(n - 1):
        for j in range(i + 2, n - 1):
            p1, p2, q1, q2 = points[i], points[i + 1], points[j], points[j + 1]
            if _orient(p1, p2, q1) * _orient(p1, p2, q2) < 0 and _orient(q1, q2, p1) * _orient(q1, q2, p2) < 0:
                return True
    return False


def procrustes_rms(a: np.ndarray, b: np.ndarray) -> float:
    """Smallest RMS distance over rotations, reflections and reversal (same point count)."""
    a = a - a.mean(axis=0)
    best = np.inf
    for bb in (b, b[::-1]):
        bb = bb - bb.mean(axis=0)
        for flip in (1.0, -1.0):
            bf = bb * np.array([1.0, flip])
            u, _, vt = np.linalg.svd(a.T @ bf)
            d = np.diag([1.0, np.sign(np.linalg.det(u @ vt))])
            rot = u @ d @ vt
            best = min(best, float(np.sqrt(np.mean(np.sum((a - bf @ rot.T) ** 2, axis=1)))))
    return best


def inside(points: np.ndarray, ws, margin=0.0) -> bool:
    x_min, x_max, y_min, y_max = ws
    return bool(
        points[:, 0].min() >= x_min + margin
        and points[:, 0].max() <= x_max - margin
        and points[:, 1].min() >= y_min + margin
        and points[:, 1].max() <= y_max - margin
    )


def test_catalogue_has_at_least_30_named_shapes():
    names = shape_names()
    assert len(names) >= 30
    assert len(set(names)) == len(names)
    assert set(REQUIRED) <= set(names)
    assert sorted(n for fam in SHAPE_FAMILIES.values() for n in fam) == sorted(names)
    assert all(SHAPES[n].family in SHAPE_FAMILIES for n in names)


@pytest.mark.parametrize("n_points", [16, 48, 128])
def test_only_loops_self_cross(n_points):
    for name, spec in SHAPES.items():
        assert self_crosses(make_shape(name, cable_length=1.0, n_points=n_points).points) == spec.self_crossing, name


def test_shapes_length_self_crossing_and_distinctness():
    shapes = {name: make_shape(name, cable_length=1.0, n_points=64) for name in SHAPES}
    for name, shape in shapes.items():
        assert shape.points.shape == (64, 2)
        assert abs(path_length(shape.points) - 1.0) <= 1e-9
        assert self_crosses(shape.points) == SHAPES[name].self_crossing, name
    assert any(spec.self_crossing for spec in SHAPES.values())
    for a, b in itertools.combinations(shapes, 2):
        assert procrustes_rms(shapes[a].points, shapes[b].points) > 0.01, (a, b)


def test_library_lengths_workspace_and_names():
    library = target_library(cable_length=ROPE, workspace=WORKSPACE, rng=np.random.default_rng(0))
    assert len(library) == 30
    assert len({t.name for t in library}) == 30
    for target in library:
        assert isinstance(target, TargetShape)
        assert target.points.shape == (64, 2)
        assert abs(target.length - ROPE) <= 1e-9 * ROPE
        assert inside(target.points, WORKSPACE), target.name
        assert not target.points.flags.writeable


def test_library_margin_and_point_count():
    library = target_library(
        cable_length=0.5, workspace=WORKSPACE, rng=np.random.default_rng(5), n_points=32, margin=0.03
    )
    for target in library:
        assert target.points.shape == (32, 2)
        assert abs(target.length - 0.5) <= 1e-9 * 0.5
        assert inside(target.points, WORKSPACE, margin=0.03), target.name


def test_library_deterministic_by_seed():
    a = target_library(cable_length=ROPE, workspace=WORKSPACE, rng=np.random.default_rng(42))
    b = target_library(cable_length=ROPE, workspace=WORKSPACE, rng=np.random.default_rng(42))
    c = target_library(cable_length=ROPE, workspace=WORKSPACE, rng=np.random.default_rng(43))
    assert a == b
    assert [t.name for t in a] == [t.name for t in c]
    assert all(not np.array_equal(x.points, y.points) for x, y in zip(a, c, strict=True))


def test_library_cycles_catalogue_with_unique_names():
    n = len(SHAPES)
    library = target_library(cable_length=ROPE, workspace=WORKSPACE, rng=np.random.default_rng(1), count=n + 3)
    names = [t.name for t in library]
    assert len(set(names)) == n + 3
    assert names[n:] == [f"{name}#2" for name in shape_names()[:3]]


def test_library_narrow_workspace_needs_rotation_search():
    narrow = (0.0, 0.62, 0.0, 0.1)  # a 0.6 m straight rope only fits within ~10 degrees of horizontal
    for seed in range(20):
        (target,) = target_library(cable_length=ROPE, workspace=narrow, rng=np.random.default_rng(seed), count=1)
        assert target.name == "straight"
        assert inside(target.points, narrow)


def test_library_shape_that_cannot_fit_names_shape_and_workspace():
    with pytest.raises(InvalidInputError, match=r"'straight'.*\(0\.3, 0\.9, -0\.3, 0\.3\)"):
        target_library(cable_length=1.0, workspace=WORKSPACE, rng=np.random.default_rng(0))


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"rng": 0}, "rng"),
        ({"workspace": (0.0, 1.0, 0.0)}, "workspace"),
        ({"workspace": (1.0, 0.0, 0.0, 1.0)}, "workspace"),
        ({"margin": 0.5}, "margin"),
        ({"cable_length": -1.0}, "cable_length"),
        ({"count": 0}, "count"),
        ({"n_points": 1}, "n_points"),
    ],
)
def test_library_validation(kwargs, fragment):
    args = {"cable_length": ROPE, "workspace": WORKSPACE, "rng": np.random.default_rng(0), **kwargs}
    with pytest.raises(InvalidInputError, match=fragment):
        target_library(**args)


def test_make_shape_unknown_name():
    with pytest.raises(InvalidInputError, match=r"unknown shape 'blob'.*straight"):
        make_shape("blob", cable_length=1.0)


# --- files --------------------------------------------------------------------------------------

L_POINTS = [[0.0, 0.0], [0.3, 0.0], [0.3, 0.3]]  # an L of length 0.6


def test_load_json_object(tmp_path):
    path = tmp_path / "ell.json"
    path.write_text(json.dumps({"name": "my_L", "points": L_POINTS}), encoding="utf-8")
    target = load_target_file(path, cable_length=0.6, n_points=5)
    assert target.name == "my_L"
    assert target.family == "file"
    expected = np.array([[0.0, 0.0], [0.15, 0.0], [0.3, 0.0], [0.3, 0.15], [0.3, 0.3]])
    np.testing.assert_allclose(target.points, expected, atol=1e-15)


def test_load_bare_json_list_and_npy(tmp_path):
    js = tmp_path / "bare.json"
    js.write_text(json.dumps(L_POINTS), encoding="utf-8")
    npy = tmp_path / "ell.npy"
    np.save(npy, np.array(L_POINTS))
    a = load_target_file(js, cable_length=0.6)
    b = load_target_file(str(npy), cable_length=0.62)  # 3 % off: within the default 5 % tolerance
    assert (a.name, b.name) == ("bare", "ell")
    assert a.points.shape == b.points.shape == (64, 2)
    np.testing.assert_array_equal(a.points, b.points)


def _write(tmp_path: Path, name: str, content: object) -> Path:
    path = tmp_path / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    elif isinstance(content, np.ndarray):
        np.save(path, content, allow_pickle=True)
    else:
        path.write_text(str(content), encoding="utf-8")
    return path


@pytest.mark.parametrize(
    ("name", "content", "fragment"),
    [
        ("gone.json", None, "file not found"),
        ("bad.json", b'{"points": [[0, 0]] \xff}', "not valid UTF-8"),
        ("bad.json", '{"points": [[0, 0], [0.6, 0]],\n  oops}', "invalid JSON at line 2 column 3"),
        ("keys.json", '{"pts": [[0, 0], [0.6, 0]]}', 'no "points" key'),
        ("triples.json", "[[0, 0, 0], [0.6, 0, 0]]", r"\[x, y\] number pairs"),
        ("strings.json", '[["0", "0"], ["0.6", "0"]]', r"\[x, y\] number pairs"),
        ("nan.json", "[[0, 0], [NaN, 0]]", "NaN or infinity"),
        ("one.json", "[[0, 0]]", "at least 2 points"),
        ("long.json", "[[0, 0], [0.7, 0]]", "path length 0.7 m differs from cable_length 0.6 m"),
        ("wide.npy", np.zeros((4, 3)), r"shape \(n, 2\), got shape \(4, 3\)"),
        ("inf.npy", np.array([[0.0, 0.0], [np.inf, 0.0]]), "NaN or infinity"),
        ("obj.npy", np.array([[0.0, None], [0.6, 0.0]], dtype=object), "cannot load the .npy"),
        ("text.npy", "[[0, 0], [0.6, 0]]", "not a .npy file"),
        ("cplx.npy", np.array([[0j, 0j], [0.6 + 0j, 0j]]), "numeric"),
        ("points.txt", "0 0\n0.6 0\n", "unknown extension '.txt'; valid extensions: .json, .npy"),
    ],
)
def test_load_errors_are_one_line_starting_with_the_path(tmp_path, name, content, fragment):
    path = tmp_path / name if content is None else _write(tmp_path, name, content)
    with pytest.raises(InvalidInputError, match=fragment) as info:
        load_target_file(path, cable_length=0.6)
    message = str(info.value)
    assert message.startswith(f"{path}: ")
    assert "\n" not in message


def test_load_directory_and_tolerance(tmp_path):
    folder = tmp_path / "dir.json"
    folder.mkdir()
    with pytest.raises(InvalidInputError, match="not a regular file"):
        load_target_file(folder, cable_length=0.6)
    path = _write(tmp_path, "ok.json", "[[0, 0], [0.7, 0]]")
    assert load_target_file(path, cable_length=0.6, tolerance=0.2).length == pytest.approx(0.7)
    with pytest.raises(InvalidInputError, match="tolerance"):
        load_target_file(path, cable_length=0.6, tolerance=-1.0)
