"""Each sidebar panel's ``draw`` against a recording layout that checks every property, operator (and its
properties) and icon it names exists on the real RNA — a typo fails here, not in front of a user."""
from __future__ import annotations

import bpy
import pytest

import kirin_addon
from kirin_addon import blender_io, panels, takes

ICONS = set(bpy.types.UILayout.bl_rna.functions["label"].parameters["icon"].enum_items.keys())


class OpProps:
    def __init__(self, idname, rna, log):
        object.__setattr__(self, "_idname", idname)
        object.__setattr__(self, "_rna", rna)
        object.__setattr__(self, "_log", log)

    def __setattr__(self, name, value):
        assert name in self._rna.properties, f"operator {self._idname} has no property {name!r}"
        self._log.append(("op_prop", self._idname, name))


class Recorder:
    """Stands in for UILayout: every call is checked against the RNA and recorded."""

    def __init__(self, log=None):
        self.log = [] if log is None else log
        self.use_property_split = self.use_property_decorate = False
        self.active = self.enabled = True
        self.scale_y = self.scale_x = 1.0
        self.alignment = "EXPAND"

    def _sub(self, *a, **k):
        return Recorder(self.log)

    row = column = box = split = column_flow = grid_flow = _sub

    def separator(self, **k):
        pass

    def _icon(self, k):
        icon = k.get("icon")
        if icon is not None:
            assert icon in ICONS, f"unknown icon {icon!r}"

    def label(self, text="", icon="NONE", **k):
        self._icon({"icon": icon})
        self.log.append(("label", text))

    def progress(self, factor=0.0, type="BAR", text=""):
        assert 0.0 <= factor <= 1.0
        self.log.append(("progress", factor, text))

    def prop_enum(self, data, prop, value, **k):
        self._icon(k)
        assert prop in data.bl_rna.properties, f"{type(data).__name__} has no property {prop!r}"
        assert value in data.bl_rna.properties[prop].enum_items.keys(), f"{prop} has no item {value!r}"
        self.log.append(("prop", type(data).__name__, prop))
        self.log.append(("prop_enum", prop, value))

    def menu(self, idname, **k):
        self._icon(k)
        assert hasattr(bpy.types, idname), f"unknown menu {idname!r}"
        self.log.append(("menu", idname))

    def prop(self, data, prop, **k):
        self._icon(k)
        assert data is not None, f"prop {prop!r} drawn on None"
        assert prop in data.bl_rna.properties, f"{type(data).__name__} has no property {prop!r}"
        self.log.append(("prop", type(data).__name__, prop))

    def prop_search(self, data, prop, search_data, search_prop, **k):
        self.prop(data, prop, **k)
        assert search_prop in search_data.bl_rna.properties, f"{type(search_data).__name__} has no {search_prop!r}"
        self.log.append(("prop_search", type(data).__name__, prop, search_prop))

    def operator(self, idname, **k):
        self._icon(k)
        mod, name = idname.split(".")
        try:
            rna = getattr(getattr(bpy.ops, mod), name).get_rna_type()
        except (AttributeError, KeyError):
            raise AssertionError(f"unknown operator {idname!r}") from None
        self.log.append(("operator", idname))
        return OpProps(idname, rna, self.log)


def _draw_all(context) -> list:
    log = []
    for cls in panels.CLASSES:
        if issubclass(cls, bpy.types.Menu):
            continue
        assert cls.bl_category == "Kirin" and cls.bl_space_type == "VIEW_3D" and cls.bl_region_type == "UI"
        fake = type("P", (), {})()
        fake.layout = Recorder(log)
        cls.draw(fake, context)
    return log


@pytest.fixture
def addon():
    kirin_addon.register()
    yield
    kirin_addon.unregister()


def test_panels_with_nothing_selected(addon):
    log = _draw_all(bpy.context)
    assert ("operator", "kirin.auto_rig") in log and ("operator", "kirin.generate") in log
    assert ("operator", "kirin.export") in log
    assert [c.bl_label for c in panels.CLASSES if issubclass(c, bpy.types.Panel)] == ["Asset", "Motion", "Takes",
                                                                                  "Export", "Your Rig", "Bone Map"]
    assert "Select your own rigged quadruped" in " ".join(e[1] for e in log if e[0] == "label")     # (Your Rig)
    # the optional Rodin source is drawn, with the reason it is unavailable (offline here)
    assert ("operator", "kirin.rodin_mesh") in log
    assert ("label", "Rodin needs online access") in log


def test_panels_with_a_rig_and_takes(addon, shipped_template):
    from kirin_core.motion.clip import MotionClip
    from kirin_core.motion.walk_cycle import walk_cycle
    j = shipped_template.rest_joints(None)
    arm, mesh = blender_io.rigged_mesh("Kirin", shipped_template.v_template, shipped_template.faces,
                                       shipped_template.weights, j)
    r, t = walk_cycle(j, 1.0, 20)
    clip = MotionClip.from_matrices(20, r, t, j)
    takes.bake_take(arm, clip, "walk_a")
    takes.bake_take(arm, clip, "walk_b")
    bpy.context.view_layer.objects.active = mesh           # the mesh selected: its rig is meant
    log = _draw_all(bpy.context)
    assert ("prop", "Action", "name") in log
    assert ("op_prop", "kirin.take_push_nla", "action") in log and ("op_prop", "kirin.take_delete", "action") in log
    assert any(e[0] == "label" and "Rig: Kirin" in e[1] for e in log)
    # every Kirin scene property the panels show exists; every one of them is shown somewhere
    shown = {e[2] for e in log if e[0] == "prop" and e[1] == "KirinSceneProperties"}
    declared = {p.identifier for p in bpy.types.Scene.bl_rna.properties["kirin"].fixed_type.properties} - {
        "rna_type", "name", "recent_prompts", "last_kind", "last_level", "last_summary",   # drawn as text, a menu
        "segments", "segment_index"}           # (the sequence: each part's own prompt and seconds, one row each)
    assert declared <= shown, declared - shown


def test_the_recorder_catches_typos(addon):
    rec = Recorder()
    with pytest.raises(AssertionError, match="no property"):
        rec.prop(bpy.context.scene.kirin, "promtp")
    with pytest.raises(AssertionError, match="unknown operator"):
        rec.operator("kirin.genrate")
    with pytest.raises(AssertionError, match="no property"):
        rec.operator("kirin.take_use").actoin = "x"
    with pytest.raises(AssertionError, match="unknown icon"):
        rec.label(text="x", icon="NOT_AN_ICON")


def test_the_preferences_draw_their_fields(addon):
    from kirin_addon.properties import KirinPreferences
    log = []
    # a stand-in ``self`` that carries the registered class's RNA, so every prop() is checked against it
    fake = type("Prefs", (), {"layout": Recorder(log), "bl_rna": KirinPreferences.bl_rna})()
    KirinPreferences.draw(fake, bpy.context)
    assert {e[2] for e in log if e[0] == "prop"} == {"model_folder", "threads", "rodin_key"}
    assert KirinPreferences.bl_rna.properties["rodin_key"].subtype == "PASSWORD"     # never shown in clear


def test_your_rig_panels_with_a_mapped_rig(addon):
    """A user's own rig (the Quaternius horse, its skeleton kept): Map Bones, then the map's 35 rows, each a bone
    search field over the rig's bones, the unmapped ones said so, Reset to Automatic and the bake settings."""
    from kirin_addon import retarget_rig
    from kirin_core.data.quaternius import data_dir
    if not (data_dir() / "Horse.glb").is_file():
        pytest.skip("shared Quaternius data missing")
    arm = retarget_rig.import_rig_file(data_dir() / "Horse.glb")
    bpy.context.view_layer.objects.active = arm
    log = _draw_all(bpy.context)
    assert ("operator", "kirin.map_bones") in log and ("operator", "kirin.bake_onto_rig") not in log
    assert bpy.ops.kirin.map_bones() == {"FINISHED"}
    log = _draw_all(bpy.context)
    searches = [e for e in log if e[0] == "prop_search" and e[1] == "KirinJointBone"]
    assert len(searches) == 35 and all(e[2:] == ("bone", "bones") for e in searches)
    assert ("label", "Mouth (unmapped)") in log and ("label", "LLeg1") in log
    assert ("operator", "kirin.bone_map_reset") in log and ("operator", "kirin.bake_onto_rig") in log
    assert ("prop_search", "KirinBoneMap", "bake_take", "actions") in log
    arm.data.kirin_bone_map.bake_source = "FILE"
    assert ("prop", "KirinBoneMap", "bake_file") in _draw_all(bpy.context)
