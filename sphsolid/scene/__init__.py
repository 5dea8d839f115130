"""Scenes: TOML files parsed into frozen dataclasses (``schema.py``) by ``loader.py``."""
from .loader import SceneError, dump_scene, iter_keys, load_scene, scene_to_dict
from .schema import Scene

__all__ = ["Scene", "SceneError", "load_scene", "dump_scene", "scene_to_dict", "iter_keys"]
