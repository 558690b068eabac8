"""The ``projection`` release rule: the grasped key point projected onto the target path (Sec. V-C)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from manipipe.core.errors import InvalidInputError
from manipipe.core.interfaces.release import ReleaseRule
from manipipe.core.types import GraspTarget, ReleaseTarget, State

from .config import ProjectionReleaseConfig
from .dlo.grid import cell_bounds, cell_of_pixel
from .dlo.path import path_tangent
from .dlo.release import plan_projection_release, projection_index
from .representation import image_angle_to_world_yaw
from .state import RopeState

if TYPE_CHECKING:
    from manipipe.core.testing.examples import ContractExamples


class PathProjectionRelease(ReleaseRule):
    """Release grasped key point ``p_k`` of the current path (n points) at ``p*_s`` of the target (m points).

    ``s = floor(k m / n + 1/2)`` with the target oriented so that A* is the end closest to A. The
    gripper turns by the difference between the rope's direction at the release (target) and at
    the grasp (current): line fits in the two cells' windows, made consistent across the pi
    ambiguity by the path order. A void grasp releases where it grasped (nothing moves).
    """

    Config = ProjectionReleaseConfig
    config: ProjectionReleaseConfig

    @classmethod
    def contract_examples(cls, rng: np.random.Generator) -> ContractExamples:
        """The rope examples the contract-test kit feeds this class (see :mod:`.contract_examples`)."""
        from .contract_examples import rope_contract_examples

        return rope_contract_examples(rng)

    def _release(self, *, state: State, grasp: GraspTarget) -> ReleaseTarget:
        if not isinstance(state, RopeState):
            raise InvalidInputError(f"{self.registry_name}: needs a RopeState, got {type(state).__name__}")
        camera = state.camera
        if camera is None:
            raise InvalidInputError(f"{self.registry_name}: the state has no camera")
        path = state.current_path
        if grasp.void or grasp.path_index is None or path is None:
            return ReleaseTarget(pixel=grasp.pixel, world=grasp.world, angle=grasp.angle, rotation=0.0)
        height, width = camera.height, camera.width
        rows, cols = state.values.shape
        target = state.target_path
        if self.config.angle == "path_tangent" or state.current_mask is None or state.target_mask is None:
            s = projection_index(grasp.path_index, n=len(path), m=len(target))
            pixel = target[s].copy()
            g_t, r_t = path_tangent(path, grasp.path_index), path_tangent(target, s)
            grasp_angle = float(np.arctan2(g_t[1], g_t[0]))
            release_angle = float(np.arctan2(r_t[1], r_t[0]))
        else:
            gi, gj = cell_of_pixel(float(path[grasp.path_index, 0]), float(path[grasp.path_index, 1]),
                                   height=height, width=width, rows=rows, cols=cols)
            s0 = projection_index(grasp.path_index, n=len(path), m=len(target))
            ri, rj = cell_of_pixel(float(target[s0, 0]), float(target[s0, 1]),
                                   height=height, width=width, rows=rows, cols=cols)
            plan = plan_projection_release(
                current_path=path, target_path=target, grasp_index=grasp.path_index,
                current_mask=state.current_mask, target_mask=state.target_mask,
                grasp_bounds=cell_bounds(gi, gj, height=height, width=width, rows=rows, cols=cols),
                release_bounds=cell_bounds(ri, rj, height=height, width=width, rows=rows, cols=cols),
            )
            s, pixel = plan.release_index, plan.release_point
            grasp_angle, release_angle = plan.grasp_angle, plan.release_angle
        world = camera.pixel_to_plane(pixel[None, :], plane_z=state.table_height)[0]
        if state.target_world is not None and len(state.target_world) == len(target):
            world = np.array([state.target_world[s, 0], state.target_world[s, 1], state.table_height])
        grasp_yaw = image_angle_to_world_yaw(camera, pixel=path[grasp.path_index], angle=grasp_angle,
                                             plane_z=state.table_height)
        release_yaw = image_angle_to_world_yaw(camera, pixel=pixel, angle=release_angle, plane_z=state.table_height)
        rotation = float(np.angle(np.exp(1j * (release_yaw - grasp_yaw))))
        return ReleaseTarget(pixel=pixel, world=world, angle=release_yaw, rotation=rotation, path_index=s)
