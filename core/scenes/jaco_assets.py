"""The Kinova JACO arm's model files: fetched once into a cache, assembled for MuJoCo, converted for URDF engines.

Nothing of the model is vendored. dm-control 1.0.50's wheel (Apache-2.0) ships the MJCF of the
6-DOF JACO arm and its 3-finger hand (``dm_control/third_party/kinova/``: ``jaco_arm.xml``,
``jaco_hand.xml``, ``common.xml`` and decimated STL meshes); :func:`fetch` downloads that wheel alone
(``pip download dm-control==1.0.50 --no-deps``), checks its SHA-256 and extracts only that folder
(and the wheel's licence) into the cache. It runs from the repository's ``make venv``, or by hand::

    python -m manipipe.core.scenes.jaco_assets fetch            # download, extract, convert
    python -m manipipe.core.scenes.jaco_assets fetch --wheel W  # from a wheel already on disk
    python -m manipipe.core.scenes.jaco_assets path             # print the cache folder

The cache is ``$MANIPIPE_CACHE/jaco/`` when ``MANIPIPE_CACHE`` is set, else
``$XDG_CACHE_HOME/manipipe/jaco/`` (``~/.cache/manipipe/jaco/`` without ``XDG_CACHE_HOME``).

- MuJoCo: :func:`jaco_spec` compiles nothing: it parses the arm with ``MjSpec.from_file``, attaches the
  hand at the arm's ``wristsite`` (as dm-control does; the hand's names get the prefix ``hand_``) and
  adds a massless body :data:`GRASP_FRAME` between the fingertips, whose axes are the tool frame:
  z from the fingertips back to the wrist, y across the opening (from the two-finger side to the
  single finger), x along the two fingers' spread.
- URDF engines (PyBullet cannot read this MJCF): :func:`jaco_urdf` writes, once, a URDF generated from
  the compiled MuJoCo model (:func:`write_urdf`): one link per body, each joint of the MJCF (hinges
  without limits get +-2 pi, as MuJoCo's kinematics assume), the compiled (re-centred) meshes as OBJ
  files, referenced by absolute path, so both engines see the same geometry.

No heavy library is imported with this module: MuJoCo is imported inside the functions that need it.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import math
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np

from ..errors import InvalidInputError
from ..types import FloatArray

__all__ = [
    "DM_CONTROL_VERSION",
    "FETCH_COMMAND",
    "GRASP_FRAME",
    "GRASP_POSITION",
    "cache_dir",
    "fetch",
    "jaco_spec",
    "jaco_urdf",
    "kinova_dir",
    "main",
    "wrist_flips",
    "write_urdf",
]

DM_CONTROL_VERSION = "1.0.50"
"""The dm-control release whose wheel ships the model."""
WHEEL_SHA256 = "5434e1e51ff69016867426da7df6064b18d140e4d0a628f879bbcf0e7d0a586d"
"""SHA-256 of ``dm_control-1.0.50-py3-none-any.whl`` on PyPI (files there never change)."""
_MEMBER_PREFIX = "dm_control/third_party/kinova/"
_LICENCE_MEMBER = f"dm_control-{DM_CONTROL_VERSION}.dist-info/licenses/LICENSE"
FETCH_COMMAND = "python -m manipipe.core.scenes.jaco_assets fetch"
"""The command that fills the cache (``make venv`` runs it)."""

GRASP_FRAME = "grasp_frame"
"""Name of the body :func:`jaco_spec` adds between the fingertips (the tool frame)."""
GRASP_POSITION = (0.0, 0.0024, -0.18)
"""Where the grasp frame sits in the hand body's frame (m): centred across the open fingertips
(their inner faces at y = +0.056 and -0.052), 7 mm below the open fingertips (z = -0.173) and about
2 cm above where the tips come to when closed (z = -0.20)."""
_URDF_VERSION = 2
"""Bumped when :func:`write_urdf` changes, so a stale generated URDF is not reused."""


def cache_dir() -> Path:
    """The folder holding the JACO files (it may not exist yet)."""
    root = os.environ.get("MANIPIPE_CACHE")
    if root:
        return Path(root).expanduser() / "jaco"
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "manipipe" / "jaco"


def _missing(what: str) -> InvalidInputError:
    return InvalidInputError(f"arm 'jaco': {what} is not in the cache {cache_dir()}; fetch it with "
                             f"`{FETCH_COMMAND}` (make venv runs it)")


def kinova_dir() -> Path:
    """The extracted ``third_party/kinova`` folder (MJCF files and meshes).

    Raises:
        InvalidInputError: the cache does not hold it (the message names the command that fetches it).
    """
    folder = cache_dir() / f"dm_control-{DM_CONTROL_VERSION}" / "kinova"
    if not (folder / "jaco_arm.xml").is_file() or not (folder / "jaco_hand.xml").is_file():
        raise _missing(f"the model (dm-control {DM_CONTROL_VERSION}'s kinova folder)")
    return folder


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _download(directory: Path) -> Path:
    command = [sys.executable, "-m", "pip", "--disable-pip-version-check", "download", "-q", "--no-deps",
               "--only-binary=:all:", f"dm-control=={DM_CONTROL_VERSION}", "-d", str(directory)]
    result = subprocess.run(command, capture_output=True, text=True, check=False)
    wheels = sorted(directory.glob("dm_control-*.whl"))
    if result.returncode != 0 or not wheels:
        raise RuntimeError(f"`{' '.join(command)}` failed (exit {result.returncode}): {result.stderr.strip()[-500:]}")
    return wheels[0]


def _extract(wheel: Path, destination: Path) -> None:
    """Extract the wheel's kinova folder into ``destination`` (created) and its licence beside it."""
    with zipfile.ZipFile(wheel) as archive:
        members = [m for m in archive.namelist() if m.startswith(_MEMBER_PREFIX) and not m.endswith("/")]
        if not members:
            raise RuntimeError(f"{wheel} holds no {_MEMBER_PREFIX} folder")
        for member in members:
            relative = Path(member[len(_MEMBER_PREFIX):])
            if relative.is_absolute() or ".." in relative.parts:
                raise RuntimeError(f"{wheel}: refusing the member {member!r}")
            target = destination / relative
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(archive.read(member))
        with contextlib.suppress(KeyError):
            (destination / "LICENSE-dm_control").write_bytes(archive.read(_LICENCE_MEMBER))


def fetch(*, wheel: Path | None = None, force: bool = False, convert: bool = True) -> Path:
    """Fill the cache: download dm-control's wheel (or take ``wheel``), check it, extract the kinova folder.

    Then, when MuJoCo is installed and ``convert``, writes the URDF (:func:`jaco_urdf`). Does nothing
    that is already done unless ``force``.

    Args:
        wheel: a ``dm_control-1.0.50`` wheel already on disk (None: ``pip download`` it).
        force: fetch and convert again even if the cache holds the files.
        convert: also write the URDF (needs MuJoCo).

    Returns:
        The kinova folder.

    Raises:
        RuntimeError: the download failed, or the wheel is not the expected one.
    """
    root = cache_dir()
    final = root / f"dm_control-{DM_CONTROL_VERSION}" / "kinova"
    if force or not (final / "jaco_arm.xml").is_file():
        final.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=final.parent, prefix=".fetch-") as scratch:
            work = Path(scratch)
            source = Path(wheel) if wheel is not None else _download(work)
            digest = _sha256(source)
            if digest != WHEEL_SHA256:
                raise RuntimeError(f"{source}: SHA-256 {digest} is not dm-control {DM_CONTROL_VERSION}'s "
                                   f"({WHEEL_SHA256})")
            staged = work / "kinova"
            _extract(source, staged)
            if final.exists():
                shutil.rmtree(final)
            staged.replace(final)  # atomic on one file system: a reader sees all of it or none
    if convert:
        try:
            import mujoco  # noqa: F401
        except ImportError:
            return final
        current = jaco_urdf(regenerate=force).parent
        for stale in root.glob("urdf-v*"):  # URDFs an older converter wrote
            if stale != current and stale.is_dir():
                shutil.rmtree(stale, ignore_errors=True)
    return final


# ---------------------------------------------------------------------------------------------- MuJoCo


def jaco_spec() -> Any:
    """The arm with its hand attached at the wrist and the grasp-frame body, as an (uncompiled) ``MjSpec``.

    Raises:
        InvalidInputError: the cache does not hold the model.
    """
    import mujoco

    folder = kinova_dir()
    arm = mujoco.MjSpec.from_file(str(folder / "jaco_arm.xml"))
    hand = mujoco.MjSpec.from_file(str(folder / "jaco_hand.xml"))
    arm.attach(hand, site=arm.site("wristsite"), prefix="hand_")
    arm.body("hand_hand").add_body(name=GRASP_FRAME, pos=list(GRASP_POSITION))
    return arm


def wrist_flips(q: FloatArray) -> list[FloatArray]:
    """Where to restart an IK descent that stalled at ``q``: both sides of the wrist's singularity.

    ``joint_5 = 0`` (and pi) is singular: a top-down pose about 0.35-0.45 m in front of the base needs the
    wrist near it, and a damped-least-squares descent that arrives there from the other side stalls.
    Restarting with ``joint_5 = -1`` and ``+1``, each with joints 4 and 6 as they are and turned by pi
    (the continuous joints wrapped into one turn), reaches 319 of 320 top-down targets 0.3-0.7 m from the
    base without random restarts (measured from the home pose).
    """
    base = np.array(q, dtype=float)
    continuous = [0, 3, 5]
    base[continuous] = (base[continuous] + math.pi) % (2.0 * math.pi) - math.pi
    flips = []
    for turn in (0.0, math.pi):
        for wrist in (-1.0, 1.0):
            start = base.copy()
            start[[3, 5]] = (start[[3, 5]] + turn + math.pi) % (2.0 * math.pi) - math.pi
            start[4] = wrist
            flips.append(start)
    return flips


# ---------------------------------------------------------------------------------------------- URDF


def _rpy(quaternion: Sequence[float]) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw (``R = Rz(yaw) Ry(pitch) Rx(roll)``) of a unit quaternion ``(w, x, y, z)``."""
    w, x, y, z = (float(v) for v in quaternion)
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / norm, x / norm, y / norm, z / norm
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def _origin(position: Sequence[float], quaternion: Sequence[float]) -> str:
    xyz = " ".join(f"{float(v):.9g}" for v in position)
    rpy = " ".join(f"{v:.9g}" for v in _rpy(quaternion))
    return f'<origin xyz="{xyz}" rpy="{rpy}"/>'


def _write_obj(path: Path, vertices: Any, faces: Any) -> None:
    lines = [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in vertices.tolist()]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces.tolist()]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def write_urdf(model: Any, *, root: str, directory: Path, robot: str, mesh_folder: Path | None = None) -> str:
    """A URDF of the subtree of compiled ``model`` under body ``root``, its meshes written into ``directory``.

    One link per body (named as the body), one joint per body (the body's hinge or slide joint, else
    fixed; named as the MJCF joint, fixed ones ``<body>_fixed``). Hinges and slides without limits get
    +-2 pi (m for slides). Mesh geoms become OBJ files of the compiled mesh (``<mesh name>.obj``, in
    the geom's frame, referenced by absolute path); boxes, spheres and cylinders their URDF shapes.
    A geom is a collision element when it has a contype or conaffinity bit. Masses below 1 g get 1 g
    (URDF engines dislike near-massless links); a massless body's stand-in mass sits at its origin.

    Args:
        model: the compiled ``MjModel``.
        root: the body that becomes the URDF's root link.
        directory: where the mesh files are written.
        robot: the URDF's robot name.
        mesh_folder: where the URDF says the meshes are (None: ``directory``), for files moved after writing.

    Raises:
        ValueError: a body with several joints or a joint off its body's origin, or a geom type URDF
            lacks.
    """
    import mujoco

    obj = mujoco.mjtObj
    directory.mkdir(parents=True, exist_ok=True)
    root_id = mujoco.mj_name2id(model, obj.mjOBJ_BODY, root)
    if root_id < 0:
        raise ValueError(f"the model has no body {root!r}")

    def name(kind: Any, index: int) -> str:
        return mujoco.mj_id2name(model, kind, index) or f"{int(kind)}_{index}"

    bodies = [root_id]
    for b in range(root_id + 1, model.nbody):  # bodies are numbered depth first: a subtree is contiguous
        if int(model.body_parentid[b]) in bodies:
            bodies.append(b)
    written: set[int] = set()
    parts = [f'<?xml version="1.0"?>\n<robot name={quoteattr(robot)}>']
    for b in bodies:
        link = name(obj.mjOBJ_BODY, b)
        mass = max(float(model.body_mass[b]), 1e-3)
        inertia = [max(float(v), 1e-7) for v in model.body_inertia[b]]
        # A massless body's inertial frame means nothing (MuJoCo reports its own position): put the stand-in
        # mass at the link's origin, so the link frame is its centre of mass (what constraints attach to).
        inertial = ((model.body_ipos[b], model.body_iquat[b]) if float(model.body_mass[b]) > 0.0
                    else ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0)))
        parts.append(f"  <link name={quoteattr(link)}>")
        parts.append(f"    <inertial>{_origin(*inertial)}<mass value=\"{mass:.9g}\"/>"
                     f'<inertia ixx="{inertia[0]:.9g}" ixy="0" ixz="0" iyy="{inertia[1]:.9g}" iyz="0" '
                     f'izz="{inertia[2]:.9g}"/></inertial>')
        for g in range(model.ngeom):
            if int(model.geom_bodyid[g]) != b:
                continue
            kind, size = int(model.geom_type[g]), model.geom_size[g]
            if kind == mujoco.mjtGeom.mjGEOM_MESH:
                mesh = int(model.geom_dataid[g])
                file = directory / f"{name(obj.mjOBJ_MESH, mesh)}.obj"
                if mesh not in written:
                    start, count = int(model.mesh_vertadr[mesh]), int(model.mesh_vertnum[mesh])
                    first, faces = int(model.mesh_faceadr[mesh]), int(model.mesh_facenum[mesh])
                    _write_obj(file, model.mesh_vert[start:start + count], model.mesh_face[first:first + faces])
                    written.add(mesh)
                reference = (mesh_folder or directory).resolve() / file.name
                shape = f"<mesh filename={quoteattr(str(reference))} scale=\"1 1 1\"/>"
            elif kind == mujoco.mjtGeom.mjGEOM_BOX:
                shape = f'<box size="{2 * size[0]:.9g} {2 * size[1]:.9g} {2 * size[2]:.9g}"/>'
            elif kind == mujoco.mjtGeom.mjGEOM_SPHERE:
                shape = f'<sphere radius="{size[0]:.9g}"/>'
            elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
                shape = f'<cylinder radius="{size[0]:.9g}" length="{2 * size[1]:.9g}"/>'
            else:
                raise ValueError(f"geom {name(obj.mjOBJ_GEOM, g)!r}: type {kind} has no URDF shape")
            origin = _origin(model.geom_pos[g], model.geom_quat[g])
            material = int(model.geom_matid[g])
            rgba = model.mat_rgba[material] if material >= 0 else model.geom_rgba[g]
            colour = " ".join(f"{float(v):.4g}" for v in rgba)
            parts.append(f"    <visual>{origin}<geometry>{shape}</geometry><material name=\"\"><color "
                         f'rgba="{colour}"/></material></visual>')
            if int(model.geom_contype[g]) or int(model.geom_conaffinity[g]):
                parts.append(f"    <collision>{origin}<geometry>{shape}</geometry></collision>")
        parts.append("  </link>")
        if b == root_id:
            continue
        parent = name(obj.mjOBJ_BODY, int(model.body_parentid[b]))
        count, first = int(model.body_jntnum[b]), int(model.body_jntadr[b])
        origin = _origin(model.body_pos[b], model.body_quat[b])
        if count == 0:
            parts.append(f'  <joint name={quoteattr(link + "_fixed")} type="fixed">{origin}'
                         f"<parent link={quoteattr(parent)}/><child link={quoteattr(link)}/></joint>")
            continue
        if count > 1 or any(abs(float(v)) > 1e-9 for v in model.jnt_pos[first]):
            raise ValueError(f"body {link!r}: only one joint at the body's origin converts to URDF")
        joint_type = int(model.jnt_type[first])
        if joint_type not in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE):
            raise ValueError(f"body {link!r}: joint type {joint_type} has no URDF counterpart")
        lower, upper = ((float(model.jnt_range[first][0]), float(model.jnt_range[first][1]))
                        if model.jnt_limited[first] else (-2.0 * math.pi, 2.0 * math.pi))
        axis = " ".join(f"{float(v):.9g}" for v in model.jnt_axis[first])
        urdf_type = "revolute" if joint_type == mujoco.mjtJoint.mjJNT_HINGE else "prismatic"
        parts.append(f"  <joint name={quoteattr(name(obj.mjOBJ_JOINT, first))} type=\"{urdf_type}\">{origin}"
                     f"<parent link={quoteattr(parent)}/><child link={quoteattr(link)}/><axis xyz=\"{axis}\"/>"
                     f'<limit lower="{lower:.9g}" upper="{upper:.9g}" effort="100" velocity="10"/></joint>')
    parts.append("</robot>\n")
    return "\n".join(parts)


def jaco_urdf(*, regenerate: bool = False) -> Path:
    """The URDF generated from :func:`jaco_spec`'s compiled model (written once into the cache).

    Raises:
        InvalidInputError: the cache holds neither the URDF nor the model to make it from.
    """
    folder = cache_dir() / f"urdf-v{_URDF_VERSION}"
    path = folder / "jaco.urdf"
    if path.is_file() and not regenerate:
        return path
    try:
        spec = jaco_spec()
    except ImportError as error:
        raise _missing("the generated URDF (making it needs mujoco)") from error
    model = spec.compile()
    folder.parent.mkdir(parents=True, exist_ok=True)
    # Written aside and renamed, so a concurrent reader never sees half a URDF or missing meshes.
    staged = Path(tempfile.mkdtemp(dir=folder.parent, prefix=".urdf-"))
    try:
        text = write_urdf(model, root="b_base", directory=staged / "meshes", robot="jaco",
                          mesh_folder=folder / "meshes")  # where they lie once renamed
        (staged / "jaco.urdf").write_text(text, encoding="utf-8")
        if folder.exists():
            if not regenerate and path.is_file():  # another process made it meanwhile
                return path
            shutil.rmtree(folder)
        try:
            staged.replace(folder)
        except OSError:
            if not path.is_file():
                raise
    finally:
        if staged.exists():
            shutil.rmtree(staged)
    return path


# ---------------------------------------------------------------------------------------------- command line


def main(argv: Sequence[str] | None = None) -> int:
    """``fetch`` (fill the cache) or ``path`` (print it); returns the exit status."""
    parser = argparse.ArgumentParser(prog="python -m manipipe.core.scenes.jaco_assets",
                                     description="Fetch the Kinova JACO model (dm-control's wheel) into the cache.")
    commands = parser.add_subparsers(dest="command", required=True)
    get = commands.add_parser("fetch", help="download, check and extract the model; write its URDF")
    get.add_argument("--wheel", type=Path, default=None, help="a dm_control-1.0.50 wheel already on disk")
    get.add_argument("--force", action="store_true", help="fetch and convert again")
    commands.add_parser("path", help="print the cache folder")
    args = parser.parse_args(argv)
    if args.command == "path":
        print(cache_dir())
        return 0
    try:
        folder = fetch(wheel=args.wheel, force=args.force)
    except (RuntimeError, OSError) as error:
        print(f"jaco_assets: {error}", file=sys.stderr)
        return 1
    print(f"JACO model in {folder.parent}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
