"""The work cell: table, robot base, where the person stands, working area, handover point, every object's start
and place. An input of the collaborative system (:mod:`workmate.system`) and of the simulated world alike."""

from workmate.errors import SceneFileError
from workmate.scene.model import AREAS, BUILTIN_SCENES, Scene, SceneObject, Table, load_scene, scene_from_dict

__all__ = [
    "AREAS",
    "BUILTIN_SCENES",
    "Scene",
    "SceneFileError",
    "SceneObject",
    "Table",
    "load_scene",
    "scene_from_dict",
]
