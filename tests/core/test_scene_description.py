"""The backend-neutral scene description: its elements validate what a backend could not compile."""

from __future__ import annotations

import numpy as np
import pytest

from manipipe.core.errors import InvalidInputError
from manipipe.core.scenes.description import Belt, CameraConfig, RaySensor, RigidObject, SceneDescription


def test_rigid_objects_refuse_what_no_engine_can_build():
    with pytest.raises(InvalidInputError, match="kind 'cone' is not one of box, cylinder, capsule, sphere, mesh"):
        RigidObject(name="a", kind="cone", size=(0.1,), position=(0.0, 0.0, 0.0))
    with pytest.raises(InvalidInputError, match="a mesh needs its vertices and faces"):
        RigidObject(name="a", kind="mesh", size=(), position=(0.0, 0.0, 0.0))
    with pytest.raises(InvalidInputError, match=r"a free body \(mass > 0\) must collide"):
        RigidObject(name="a", kind="box", size=(0.1, 0.1, 0.1), position=(0.0, 0.0, 0.0), mass=0.2)


def test_a_mesh_object_compares_by_its_name_and_pose_not_its_arrays():
    cube = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=float) * 0.05
    faces = np.array([[0, 1, 2], [1, 3, 2]])
    a = RigidObject(name="m", kind="mesh", size=(), position=(0.1, 0.0, 0.05), vertices=cube, faces=faces,
                    collides=True, mass=0.1)
    b = RigidObject(name="m", kind="mesh", size=(), position=(0.1, 0.0, 0.05), vertices=cube.copy(), faces=faces,
                    collides=True, mass=0.1)
    assert a == b


def test_a_description_holds_belts_and_ray_sensors_and_its_view():
    described = SceneDescription(camera=CameraConfig(width=64, height=40, look_at=(0.1, -0.05)),
                                 belts=(Belt(name="belt", size=(1.0, 0.3), position=(0.0, 0.0, 0.02),
                                             velocity=(0.1, 0.0)),),
                                 ray_sensors=(RaySensor(name="ir", origin=(0.0, -0.2, 0.04), direction=(0, 1, 0)),))
    x0, x1, y0, y1 = described.workspace()
    assert x0 < 0.1 < x1 and y0 < -0.05 < y1
    assert described.cable is None and described.layout is None and described.object_layout is None
    assert described.camera_model().width == 64
