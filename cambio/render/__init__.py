"""The environment's world: scene files, primitive meshes and headless OpenGL rendering."""

from .renderer import Renderer, gl_projection, shared_context
from .scene import (
    SHAPES,
    AvatarSpec,
    LightSpec,
    ObjectSpec,
    OverviewSpec,
    Scene,
    SceneError,
    load_scene,
    parse_scene,
)

__all__ = [
    "SHAPES", "AvatarSpec", "LightSpec", "ObjectSpec", "OverviewSpec", "Renderer", "Scene",
    "SceneError", "gl_projection", "load_scene", "parse_scene", "shared_context",
]
