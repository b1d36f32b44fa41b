"""Kirin's properties: stored on the scene (saved with the .blend file); takes are actions tagged by
:mod:`.takes`, so they live in the file too; a user rig's bone map is stored on its armature data
(``Armature.kirin_bone_map``, :mod:`.user_rig`)."""
from __future__ import annotations

import bpy
from bpy.props import (BoolProperty, CollectionProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty,
                       StringProperty)

# The ids are kirin_addon.export.ENGINE_PRESETS' keys (each preset's format comes from there; a test checks both).
ENGINES = [("none", "Plain", "Blender's defaults for the format (metres, glTF Y-up / FBX −Z forward)"),
           ("unity", "Unity", "FBX: metres, Apply Transform, −Z forward / Y up, no leaf bones"),
           ("unreal", "Unreal", "FBX: centimetre units, Z up, armature named 'Armature' (no extra root bone)"),
           ("godot", "Godot", "GLB: Y up, loopable takes named '-loop' so Godot loops them"),
           ("threejs", "three.js", "GLB: Y up, 4 influences, sampled clips for AnimationMixer")]


def _format_changed(self, context):
    """The file's extension follows the format; an engine preset of the other format falls back to Plain."""
    from .operators import engine_format, with_format_suffix
    ef = engine_format(self.export_engine)
    if ef is not None and ef != self.export_format:
        self.export_engine = "none"
    path = with_format_suffix(self.export_path, self.export_format)
    if path != self.export_path:
        self.export_path = path


def _engine_changed(self, context):
    """A preset picks its own format (the panel offers only the chosen format's; scripts may set any)."""
    from .operators import engine_format
    ef = engine_format(self.export_engine)
    if ef is not None and ef != self.export_format:
        self.export_format = ef


def _path_changed(self, context):
    """A typed .glb/.gltf/.fbx path picks that format (which keeps the extension and the format in step)."""
    from .operators import format_of_path
    fmt = format_of_path(self.export_path)
    if fmt is not None and fmt != self.export_format:
        self.export_format = fmt


class KirinRecentPrompt(bpy.types.PropertyGroup):
    text: StringProperty(name="Prompt", default="")


class KirinSegment(bpy.types.PropertyGroup):
    """One part of a long sequence (Generate Sequence): what the animal does and for how long."""
    prompt: StringProperty(name="Prompt", default="", description="What the animal does in this part")
    seconds: FloatProperty(name="Seconds", default=3.0, min=0.5, max=9.0,
                           description="Length of this part (the parts are joined without a seam)")


def _is_curve(self, obj) -> bool:
    return obj.type == "CURVE"


# Blender keeps only references to an enum callback's strings: the items must outlive the call.
_TAKE_ITEMS: list = []


def _other_takes(self, context):
    """The rig's takes other than the active one (Join With…)."""
    from . import takes
    from .operators import kirin_armature
    arm = kirin_armature(context) if context is not None else None
    active = arm.animation_data.action if arm is not None and arm.animation_data else None
    items = [(a.name, a.name, f"Join the active take with {a.name}") for a in takes.takes_of(arm) if a != active]
    _TAKE_ITEMS[:] = items or [("NONE", "(no other take)", "The rig has no other take to join with")]
    return _TAKE_ITEMS


class KirinSceneProperties(bpy.types.PropertyGroup):
    # Asset
    preset: StringProperty(
        name="Preset", default="horse",
        description="Shape preset of the template (a species such as horse, dog, cat, or a family); empty = mean shape")
    # Motion
    prompt: StringProperty(name="Prompt", default="a horse walks forward, then trots",
                           description="What the animal should do, in plain words")
    recent_prompts: CollectionProperty(type=KirinRecentPrompt, name="Recent Prompts",
                                       description="The prompts of the last Generate runs, newest first")
    use_image: BoolProperty(name="Use Image", default=False,
                            description="Condition the motion on the reference image as well (none chosen: one is rendered)")
    image_path: StringProperty(name="Image", subtype="FILE_PATH", default="",
                               description="Reference picture of the animal (PNG/JPEG)")
    seconds: FloatProperty(name="Seconds", default=4.0, min=1.0, max=10.0, description="Length of the motion")
    guidance: FloatProperty(name="Guidance", default=1.5, min=0.1, max=10.0,
                            description="Classifier-free guidance: higher follows the prompt more closely")
    jump_guidance: FloatProperty(name="Jump Guidance", default=4.0, min=0.0, max=10.0,   # sampler.FLIGHT_GUIDANCE
                                 description="How firmly a drawn jump is made to leave the ground (0: off; a prompt "
                                             "that does not ask for a jump rarely draws one)")
    seed: IntProperty(name="Seed", default=0, min=0, description="Same seed, same motion")
    variations: IntProperty(name="Variations", default=1, min=1, max=8, description="Takes per generation")
    candidates: IntProperty(name="Candidates", default=4, min=1, max=8,    # request.MAX_CANDIDATES; rerank default
                            description="Draw each take this many times and keep the one that matches the prompt "
                                        "best (1: the first draw, fastest)")
    root_motion: EnumProperty(name="Root", default="ROOT", items=[
        ("ROOT", "Root Motion", "The animal travels through the scene"),
        ("IN_PLACE", "In Place", "Keep the animal over its start point (height kept)")])
    loop: BoolProperty(name="Loopable", default=False, description="End the take on its first pose")
    foot_lock: BoolProperty(name="Foot Lock", default=True,
                            description="Keep planted paws from sliding or sinking, solved on this rig's own legs")
    # Directing (issue 23): a path to follow, marks to hit, a long sequence
    path_curve: PointerProperty(name="Path", type=bpy.types.Object, poll=_is_curve,
                                description="A curve on the ground for the animal to follow over Seconds (empty: it "
                                            "goes where the motion takes it)")
    path_own_pace: BoolProperty(name="At the Prompt's Pace", default=False,
                                description="Walk the path at the speed the prompt moves at (the take's length "
                                            "follows from the path's), instead of over Seconds")
    use_marks: BoolProperty(name="Use Marks", default=False,
                            description="Generate hits the marks (Add Mark: an Empty and a timeline marker of the "
                                        "same name): there at the marker's frame, facing the Empty's way (−Y)")
    segments: CollectionProperty(type=KirinSegment, name="Sequence",
                                 description="Prompts with their lengths, joined into one take by Generate Sequence")
    segment_index: IntProperty(name="Segment", default=0, min=0)
    # Takes: join two, re-do a range
    join_take: EnumProperty(name="Then", items=_other_takes,
                            description="The take that follows the active one")
    join_seconds: FloatProperty(name="Transition", default=2.0, min=0.5, max=6.0,
                                description="Seconds of generated motion between the two takes")
    join_prompt: StringProperty(name="Transition Prompt", default="",
                                description="What the animal does between the takes (empty: the second take's prompt)")
    redo_start: IntProperty(name="From", default=1, description="First frame to re-do (when no preview range is set)")
    redo_end: IntProperty(name="To", default=40, description="Last frame to re-do (when no preview range is set)")
    redo_prompt: StringProperty(name="Re-do Prompt", default="",
                                description="What the animal does in the range instead (empty: the take's prompt)")
    redo_seed: IntProperty(name="Re-do Seed", default=1, min=0, description="A new seed gives a new variation")
    # Export
    export_format: EnumProperty(name="Format", default="GLB", update=_format_changed, items=[
        ("GLB", "glTF (.glb)", "Binary glTF with skin and animations"), ("FBX", "FBX", "FBX, baked, no leaf bones")])
    export_engine: EnumProperty(name="Engine", default="none", items=ENGINES, update=_engine_changed,
                                description="Engine preset (only the chosen format's are offered)")
    export_bone_names: EnumProperty(name="Bone Names", default="smal", items=[
        ("smal", "SMAL Names", "The 35 joints' own names (LLeg1, RFootBack…)"),
        ("blender", "Blender .L .R", "Side suffixes Blender's X-mirror and pose flip understand (writes a bone map)"),
        ("unreal", "Unreal _l _r", "Side suffixes Unreal's mirror tables understand (writes a bone map)")])
    export_ground: EnumProperty(name="Ground Bone", default="none", items=[
        ("none", "None", "The skeleton's top bone is the root at the pelvis"),
        ("root_motion", "Root Motion", "A ground bone on the floor under the pelvis carries the travel (engines' root "
                                       "motion)"),
        ("in_place", "In Place", "A ground bone on the floor under the pelvis; the travel is removed")])
    export_path: StringProperty(name="File", subtype="FILE_PATH", default="", update=_path_changed,
                                description="Where to write the file (empty: Export asks); the extension follows "
                                            "the format")
    # The last run's summary (operators.set_summary): which operator, its level and its lines; shown by the panels
    # until the next run. Not drawn as fields.
    last_kind: StringProperty(name="Last Run", default="")
    last_level: StringProperty(name="Last Run Level", default="INFO")
    last_summary: StringProperty(name="Last Run Summary", default="")


def _bone_edited(self, context):
    """A bone chosen by hand: the map is the user's now (Reset to Automatic brings the automatic one back)."""
    self.id_data.kirin_bone_map.source = "edited"


class KirinJointBone(bpy.types.PropertyGroup):
    """One row of a user rig's bone map: which of the rig's bones plays this Kirin joint."""
    joint: StringProperty(name="Joint", default="", description="Kirin's joint (one of the 35)")
    bone: StringProperty(name="Bone", default="", update=_bone_edited,
                         description="The rig's bone that plays this joint (empty: the rig has none)")
    auto: StringProperty(name="Automatic", default="", description="The bone the automatic map chose")


class KirinBoneMap(bpy.types.PropertyGroup):
    """A user rig's bone map and what to bake onto it, stored on the armature's data (saved with the rig)."""
    joints: CollectionProperty(type=KirinJointBone, name="Joints",
                               description="Kirin joint → the rig's bone, one row per joint (Map Bones fills it)")
    source: StringProperty(name="Map Source", default="",
                           description="'auto' (the automatic map) or 'edited' (a bone was chosen by hand)")
    bake_source: EnumProperty(name="Bake", default="TAKE", items=[
        ("TAKE", "Kirin Take", "A take Kirin made (generated or loaded on a Kirin rig)"),
        ("FILE", "Motion File", "A Kirin clip (.npz), a BVH, or an animated GLB/glTF/FBX/.blend of any quadruped")])
    bake_take: StringProperty(name="Take", default="", description="The Kirin take to bake onto this rig")
    bake_file: StringProperty(name="Motion File", subtype="FILE_PATH", default="",
                              description="The motion file to bake onto this rig (every animation in it, one "
                                          "action each)")


class KirinPreferences(bpy.types.AddonPreferences):
    """Add-on preferences (stored under the add-on's own package name, as the extension platform requires)."""
    bl_idname = __package__

    model_folder: StringProperty(name="Model Folder", subtype="DIR_PATH", default="",
                                 description="Folder with kirin_denoiser.onnx/.json to use instead of the shipped one")
    threads: IntProperty(name="Threads", default=0, min=0, max=256,
                         description="CPU threads of the motion model (0 = all)")
    rodin_key: StringProperty(name="Rodin API Key", subtype="PASSWORD", default="",
                              description="Hyper3D Rodin API key (hyper3d.ai, API Keys) for Generate Mesh with Rodin; "
                                          "used only while Blender's online access is allowed")

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.prop(self, "model_folder")
        layout.prop(self, "threads")
        box = layout.box()
        box.label(text="Hyper3D Rodin (optional online mesh source)", icon="URL")
        box.prop(self, "rodin_key")
        if not getattr(bpy.app, "online_access", False):
            box.label(text="Online access is off: Preferences → System → Network → Allow Online Access", icon="INFO")


def preferences():
    """The add-on's preferences, or None (e.g. the package is used as a library with the PyPI bpy module)."""
    addon = bpy.context.preferences.addons.get(__package__)
    return addon.preferences if addon is not None else None


CLASSES = [KirinRecentPrompt, KirinSegment, KirinSceneProperties, KirinJointBone, KirinBoneMap, KirinPreferences]


def attach() -> None:
    bpy.types.Scene.kirin = PointerProperty(type=KirinSceneProperties)
    # Why Auto-Rig refused this mesh (one sentence; empty = not refused). Shown in the Asset panel with Rig Anyway.
    bpy.types.Object.kirin_rig_refusal = StringProperty(
        name="Auto-Rig Refusal", default="",
        description="Why Auto-Rig did not rig this mesh (the fit said the rig would be unusable)")
    # A user rig's bone map (Map Bones) and bake settings, on the armature's data: saved with the rig.
    bpy.types.Armature.kirin_bone_map = PointerProperty(type=KirinBoneMap)


def detach() -> None:
    if hasattr(bpy.types.Scene, "kirin"):
        del bpy.types.Scene.kirin
    if hasattr(bpy.types.Object, "kirin_rig_refusal"):
        del bpy.types.Object.kirin_rig_refusal
    if hasattr(bpy.types.Armature, "kirin_bone_map"):
        del bpy.types.Armature.kirin_bone_map
