"""The Export panel's operator and its rules: formats, engine presets, the target path."""
from __future__ import annotations

import bpy

from kirin_core.errors import KirinError

from .common import (_poll_fail, kirin_armature, kirin_target, NO_SCENE, rig_object, scene_props, set_summary,
                     skinned_meshes, take_base)


# ---- export ------------------------------------------------------------------------------------------------------
# The format and the engine preset always agree: the Export panel offers only the presets of the chosen format, a
# preset set from a script switches the format to its own (properties._engine_changed), and the file's extension
# follows the format (typing a .fbx/.glb path picks that format). An unsaved .blend has no folder for "//", so Export
# then opens a file browser instead of writing into Blender's working directory.
FORMAT_SUFFIX = {"GLB": ".glb", "FBX": ".fbx"}
_MESH_SUFFIXES = (".glb", ".gltf", ".fbx")


def engine_format(engine: str) -> str | None:
    """The format ("GLB"/"FBX") an engine preset writes (kirin_addon.export.ENGINE_PRESETS); None for Plain."""
    from ..export import ENGINE_PRESETS
    preset = ENGINE_PRESETS.get(engine or "none")
    return str(preset["format"]).upper() if preset else None


def engines_for(fmt: str) -> list[str]:
    """The engine choices that make sense for ``fmt``: Plain, then the presets of that format."""
    from ..export import ENGINE_PRESETS
    return ["none"] + [k for k, v in ENGINE_PRESETS.items() if str(v["format"]).upper() == fmt.upper()]


def with_format_suffix(path: str, fmt: str) -> str:
    """``path`` with the extension of ``fmt`` (a .glb/.gltf/.fbx one replaced, none added); folders and "" kept."""
    import os
    if not path.strip() or path.endswith(("/", "\\")):
        return path
    root, ext = os.path.splitext(path)
    suffix = FORMAT_SUFFIX[fmt.upper()]
    if ext.lower() in _MESH_SUFFIXES:
        return root + suffix
    return path + suffix


def format_of_path(path: str) -> str | None:
    import os
    ext = os.path.splitext(path)[1].lower()
    return {".glb": "GLB", ".gltf": "GLB", ".fbx": "FBX"}.get(ext)


def export_target(context, filepath: str = "", arm=None) -> tuple[str | None, str | None]:
    """(absolute output file, None), or (None, why not) when no folder the artist chose is known: nothing given, a
    "//" path in an unsaved .blend, or a path relative to Blender's working directory."""
    import os
    p = context.scene.kirin
    raw = (filepath or p.export_path).strip()
    if not raw:
        return None, "No export file chosen yet; Export asks where to save."
    if raw.startswith("//") and not bpy.data.filepath:
        return None, "The .blend is not saved, so '//' has no folder; Export asks where to save."
    path = bpy.path.abspath(raw)
    if not os.path.isabs(path):
        return None, f"{raw!r} is not a full path; Export asks where to save."
    if os.path.isdir(path) or raw.endswith(("/", "\\")):
        path = os.path.join(path, take_base(arm.name if arm is not None else "kirin"))
    return os.path.normpath(with_format_suffix(path, p.export_format)), None


NEED_EXPORTABLE = "Select a Kirin rig, a rig with Kirin takes baked onto it, or its mesh to export it."


def export_armature(context):
    """(the armature Export writes, whether it is Kirin's own): a Kirin rig, else the user's own rig once Kirin takes
    can be baked onto it (its bone map stored by Map Bones); (None, False) otherwise."""
    from ..user_rig import has_bone_map
    arm = kirin_armature(context)
    if arm is not None:
        return arm, True
    rig = rig_object(kirin_target(context))
    if rig is not None and has_bone_map(rig):
        return rig, False
    return None, False


def _blocking_file(path: str) -> str | None:
    """The first ancestor of ``path`` that exists and is not a folder, else None."""
    import os
    probe = os.path.dirname(path)
    while probe and not os.path.exists(probe):
        parent = os.path.dirname(probe)
        if parent == probe:
            return None
        probe = parent
    return probe if probe and not os.path.isdir(probe) else None


class KIRIN_OT_export(bpy.types.Operator):
    """Export the selected Kirin rig and its skinned meshes (glTF or FBX, with the chosen engine preset); asks where
    when no folder was chosen, and before replacing a file"""

    bl_idname = "kirin.export"
    bl_label = "Export"
    bl_options = {"REGISTER"}

    filepath: bpy.props.StringProperty(name="File", subtype="FILE_PATH", default="", options={"SKIP_SAVE"},
                                       description="Empty = the panel's file")
    filter_glob: bpy.props.StringProperty(default="*.glb;*.fbx", options={"HIDDEN"})
    check_existing: bpy.props.BoolProperty(default=True, options={"HIDDEN"})   # the browser marks an existing file
    overwrite: bpy.props.BoolProperty(name="Overwrite", default=False, options={"SKIP_SAVE"},
                                      description="Replace an existing file (from the panel, Export asks first)")
    from_browser: bpy.props.BoolProperty(default=False, options={"HIDDEN", "SKIP_SAVE"})

    @classmethod
    def poll(cls, context):
        if scene_props(context) is None:
            return _poll_fail(cls, NO_SCENE)
        return True if export_armature(context)[0] is not None else _poll_fail(cls, NEED_EXPORTABLE)

    def invoke(self, context, event):
        import os
        arm, _ = export_armature(context)
        path, _ = export_target(context, self.filepath, arm)
        if path is None:                       # no folder the artist chose: ask, next to the .blend or at home
            folder = os.path.dirname(bpy.data.filepath) if bpy.data.filepath else os.path.expanduser("~")
            name = take_base(arm.name if arm is not None else "kirin") + FORMAT_SUFFIX[context.scene.kirin.export_format]
            self.filepath = os.path.join(folder, name)
            self.from_browser = True
            context.window_manager.fileselect_add(self)
            return {"RUNNING_MODAL"}
        self.filepath = path
        if os.path.exists(path) and not self.overwrite:
            self.overwrite = True
            try:
                return context.window_manager.invoke_confirm(
                    self, event, title="Replace the file?", message=f"{path} exists. Replace it?",
                    confirm_text="Replace", icon="WARNING")
            except TypeError:                  # Blender before 4.1: the plain confirmation
                return context.window_manager.invoke_confirm(self, event)
        return self.execute(context)

    def execute(self, context):
        import os

        from .. import export
        p = context.scene.kirin
        made = []
        try:
            arm, own = export_armature(context)
            if arm is None:
                raise KirinError(NEED_EXPORTABLE)
            ground = None if p.export_ground == "none" else p.export_ground
            if not own and ground:
                raise KirinError(f"The ground bone goes above a Kirin rig's root; {arm.name!r} is your own rig, so "
                                 "export it with Ground Bone set to None.")
            bone_names = p.export_bone_names if own else "smal"    # a user's rig keeps its own bone names
            if self.from_browser and format_of_path(self.filepath) and format_of_path(self.filepath) != p.export_format:
                p.export_format = format_of_path(self.filepath)      # a .fbx chosen in the browser means FBX
            path, why = export_target(context, self.filepath, arm)
            if path is None:
                raise KirinError(why.replace("Export asks where to save", "choose an export file"))
            ef = engine_format(p.export_engine)
            if ef is not None and ef != p.export_format:
                label = export.ENGINE_PRESETS[p.export_engine]["label"]
                raise KirinError(f"The {label} preset writes {ef}; choose Format {ef} or another engine.")
            blocker = _blocking_file(path)
            if blocker is not None:
                raise KirinError(f"Cannot write {path}: {blocker} is not a folder.")
            overwrite = self.overwrite or self.from_browser      # the browser showed the existing file in red
            if os.path.exists(path) and not overwrite:
                raise KirinError(f"{path} already exists; Export from the panel asks before replacing it "
                                 "(scripts: overwrite=True).")
            folder = os.path.dirname(path)
            probe = folder
            while probe and not os.path.exists(probe):
                made.append(probe)
                probe = os.path.dirname(probe)
            if made:
                try:
                    os.makedirs(folder, exist_ok=True)
                except OSError as exc:
                    made = []
                    raise KirinError(f"Cannot create the folder {folder}: {exc.strerror or exc}.") from None
            out = export.export_asset(path, fmt=p.export_format.lower(), engine=p.export_engine,
                                      overwrite=overwrite, objects=[arm, *skinned_meshes(arm)],
                                      bone_names=bone_names, ground=ground)
        except KirinError as exc:
            for d in made:                      # a folder made for a file that was not written goes again
                try:
                    os.rmdir(d)
                except OSError:
                    break
            self.report({"ERROR"}, str(exc))
            set_summary(context, "Export", [str(exc)], "ERROR")
            return {"CANCELLED"}
        raw = (self.filepath or p.export_path).strip()
        p.export_path = bpy.path.relpath(str(out)) if raw.startswith("//") and bpy.data.filepath else str(out)
        lines = [f"Wrote {out}."]
        if not own and p.export_bone_names != "smal":
            lines.append(f"{arm.name} is your own rig: its bone names are kept.")
        elif p.export_bone_names != "smal":
            lines.append(f"Bone map: {out.with_suffix('.bonemap.json').name}.")
        if made:
            lines.append(f"Created the folder {folder}.")
        for line in lines:
            self.report({"INFO"}, line)
        set_summary(context, "Export", lines, "INFO")
        return {"FINISHED"}


CLASSES = [KIRIN_OT_export]
