"""One abstract base class per pipeline role."""

from .component import Component
from .model import Prediction, TransitionModel
from .perception import Perception
from .planner import Planner
from .policy import GraspPolicy
from .primitive import MotionPrimitive
from .release import ReleaseRule
from .representation import ShapeRepresentation
from .robot import Robot
from .simulator import Scene, SceneConfig, Simulator
from .task import Task

ROLES: dict[str, type[Component]] = {
    "simulator": Simulator,
    "perception": Perception,
    "representation": ShapeRepresentation,
    "policy": GraspPolicy,
    "release": ReleaseRule,
    "primitive": MotionPrimitive,
    "planner": Planner,
    "task": Task,
}
"""The role (registry kind) of each spec component and the base class its plugins derive from."""

__all__ = [
    "ROLES",
    "Component",
    "GraspPolicy",
    "MotionPrimitive",
    "Perception",
    "Planner",
    "Prediction",
    "ReleaseRule",
    "Robot",
    "Scene",
    "SceneConfig",
    "ShapeRepresentation",
    "Simulator",
    "Task",
    "TransitionModel",
]
