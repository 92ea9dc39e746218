"""Visualisation: the scene of a compiled model, meshcat replays (static HTML, live on 127.0.0.1)."""

from .scene import PoseSampler, Primitive, Scene, scene_from_model
from .viewer import Replay, serve, static_html, write_html

__all__ = ["PoseSampler", "Primitive", "Replay", "Scene", "scene_from_model", "serve", "static_html",
           "write_html"]
