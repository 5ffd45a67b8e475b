"""
Scenes
======

The scene file is the contract between lightlab's renderer and the Mitsuba bridge: one TOML file,
one truth. :mod:`lightlab.scene.schema` holds the validated value types, :mod:`lightlab.scene.loader`
turns a file into them (every error one line naming the file and key), and
:mod:`lightlab.scene.checks` names the validations a scene can ask for.

- :func:`load_scene` (from :mod:`lightlab.scene.loader`), :class:`Scene`, :func:`reference_scene_paths`
  (the shipped scenes: package data of ``lightlab.reference_scenes``, read through importlib.resources,
  so an installed wheel finds them as a checkout does).
"""

from lightlab.scene.loader import load_scene, reference_scene_paths
from lightlab.scene.schema import Scene

__all__ = ["load_scene", "reference_scene_paths", "Scene"]
