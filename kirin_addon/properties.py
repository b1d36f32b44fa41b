"""Kirin's properties: stored on the scene, so they are saved with the .blend file."""
from __future__ import annotations

import bpy
from bpy.props import FloatProperty, PointerProperty, StringProperty


class KirinSceneProperties(bpy.types.PropertyGroup):
    preset: StringProperty(
        name="Preset", default="horse",
        description="Shape preset of the template (a species such as horse, dog, cat, or a family); empty = mean shape")
    seconds: FloatProperty(name="Seconds", default=4.0, min=0.5, max=60.0,
                           description="Length of the built-in walk cycle")


CLASSES = [KirinSceneProperties]


def attach() -> None:
    bpy.types.Scene.kirin = PointerProperty(type=KirinSceneProperties)


def detach() -> None:
    if hasattr(bpy.types.Scene, "kirin"):
        del bpy.types.Scene.kirin
