"""Kirin motion on the user's own rig in the add-on (issue 19 §2): Map Bones stores the automatic map with the rig
(it survives a save and reload), a joint corrected by hand is what the bake uses, Bake Take onto Rig keys the user's
own bones (bone names, rest pose and skin unchanged) with the paws planted on the ground; bad input is one sentence
and changes nothing."""
from __future__ import annotations

import bpy
import numpy as np
import pytest

import kirin_addon
from kirin_addon import blender_io, takes, user_rig
from kirin_addon import retarget_rig as RR
from kirin_core.data.quaternius import data_dir
from kirin_core.motion.features import contact_runs
from kirin_core.motion.resample import resample
from kirin_core.motion.retarget import clip_onto_rig, hip_to_paw_length
from bpy_rigs import chain_armature, rigify_metarig  # noqa: E402

needs_quaternius = pytest.mark.skipif(not (data_dir() / "Horse.glb").is_file(), reason="shared Quaternius data missing")
FPS = 20
# Per rig: a joint corrected by hand (joint → another bone of the rig) that changes the baked pose.
CORRECTION = {"Horse": ("Head", "Neck3"), "Wolf": ("Head", "Neck3")}


@pytest.fixture
def addon():
    kirin_addon.register()
    yield
    kirin_addon.unregister()


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    """A 3 s walk on the shipped template's horse (what a generated take carries)."""
    from kirin_core.body.model import default_model_path, load_default_model
    from kirin_core.motion.clip import MotionClip
    from kirin_core.motion.walk_cycle import walk_cycle
    if not default_model_path().exists():
        pytest.skip("the shipped template is not built yet")
    model = load_default_model()
    rest = model.rest_joints(model.preset("horse"))
    return MotionClip.from_matrices(FPS, *walk_cycle(rest, 3.0, FPS), rest, name="walk",
                                    captions=["a horse walks forward"])


def _kirin_take(clip):
    """A Kirin take (an action with its clip stored) on a Kirin armature in the scene."""
    arm = blender_io.build_armature("KirinHorse", clip.rest_joints)
    return takes.bake_take(arm, clip, "walk_s0")


def _select(obj) -> None:
    for o in bpy.context.view_layer.objects:
        o.select_set(o == obj)
    bpy.context.view_layer.objects.active = obj


def _rest_state(arm) -> tuple:
    groups = sorted(g.name for m in RR.skinned_meshes(arm) for g in m.vertex_groups)
    return [b.name for b in arm.data.bones], RR.rest_matrices(arm), groups


def _paw_contact_errors(arm, motion, rig, frame_start: int) -> tuple[float, float, float]:
    """(mean slip, max slip, max height error) of the planted paw tips — the tail of each leg's last bone, from the
    pose-bone world matrices Blender evaluates — over the take's contact runs: slip is the farthest a tip gets from
    the run's mean place (the core's ``RigMotion.foot_slip``, measured here on what Blender plays), height error how
    far it is from its rest height (the floor it stood on)."""
    mw = np.array(arm.matrix_world)
    last = [motion.bone_map.chains[k][-1] for k in ("LF", "RF", "LB", "RB")]
    rest_z = [rig.tails[rig.index[b], 2] for b in last]
    n = motion.heads.shape[0]
    tips = np.empty((n, 4, 3))
    for f in range(n):
        bpy.context.scene.frame_set(frame_start + f)
        for k, b in enumerate(last):
            tips[f, k] = mw[:3, :3] @ np.array(arm.pose.bones[b].tail) + mw[:3, 3]
    slips, height = [], 0.0
    for k in range(4):
        for a, e in contact_runs(motion.contacts[:, k]):
            if e - a < 2:
                continue
            run = tips[a:e, k]
            slips.append(float(np.linalg.norm(run - run.mean(0), axis=1).max()))
            height = max(height, float(np.abs(run[:, 2] - rest_z[k]).max()))
    return float(np.mean(slips)), float(np.max(slips)), height


@needs_quaternius
@pytest.mark.parametrize("species", ["Horse", "Wolf"])
def test_map_save_reload_correct_and_bake(species, addon, walk, tmp_path):
    take = _kirin_take(walk)
    arm = RR.import_rig_file(data_dir() / f"{species}.glb")
    names0, rest0, groups0 = _rest_state(arm)
    _select(arm)
    assert bpy.ops.kirin.map_bones() == {"FINISHED"}
    stored = user_rig.stored_joints(arm)
    mapped = [j for j, b in stored.items() if b]
    print(f"\n{species}: {len(mapped)}/35 joints mapped onto {len(arm.data.bones)} bones; unmapped "
          f"{sorted(set(stored) - set(mapped))}")
    assert len(stored) == 35 and stored["LLeg1"] == "FrontUpperLeg.L" and stored["RFootBack"]
    assert len(mapped) >= 30 and arm.data.kirin_bone_map.source == "auto"
    # saved with the rig: the map is on the armature's data in the .blend
    path, arm_name, take_name = tmp_path / f"{species}.blend", arm.name, take.name
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.open_mainfile(filepath=str(path))
    arm = bpy.data.objects[arm_name]
    assert user_rig.stored_joints(arm) == stored and user_rig.edited_joints(arm) == []
    # one joint corrected by hand (as the panel's bone search field does)
    joint, bone = CORRECTION[species]
    assert stored[joint] != bone and bone in arm.data.bones
    next(r for r in arm.data.kirin_bone_map.joints if r.joint == joint).bone = bone
    assert user_rig.edited_joints(arm) == [joint] and arm.data.kirin_bone_map.source == "edited"
    # bake the Kirin take onto the user's bones
    take = bpy.data.actions[take_name]
    arm.data.kirin_bone_map.bake_source, arm.data.kirin_bone_map.bake_take = "TAKE", take.name
    _select(arm)
    n_actions = len(bpy.data.actions)
    assert bpy.ops.kirin.bake_onto_rig() == {"FINISHED"}
    assert len(bpy.data.actions) == n_actions + 1
    action = arm.animation_data.action
    assert action.name == f"walk_s0_{arm.name}" and action in takes.takes_of(arm)
    fcurves = blender_io.action_fcurves(action, arm)
    keyed = {fc.data_path.split('"')[1] for fc in fcurves}
    assert keyed == set(names0)                                  # the user's own bones, every one
    assert all(len(fc.keyframe_points) == len(fcurves[0].keyframe_points) > 30 for fc in fcurves)
    # the bones, rest pose and skin as they were
    names1, rest1, groups1 = _rest_state(arm)
    assert names1 == names0 and groups1 == groups0 and np.abs(rest1 - rest0).max() < 1e-6
    # the bake used the corrected map: Blender's pose equals the core's retarget with it, not with the automatic one
    scene = bpy.context.scene
    fps = scene.render.fps / scene.render.fps_base
    rig = user_rig.rig_skeleton(arm)
    clip = resample(takes.take_clip(take), fps)
    motion = clip_onto_rig(clip, rig, user_rig.stored_bone_map(arm, rig))
    auto = clip_onto_rig(clip, rig, user_rig.automatic_map(arm))
    assert motion.bone_map.joints[joint] == bone
    mw = np.array(arm.matrix_world)
    f = motion.heads.shape[0] // 2
    scene.frame_set(scene.frame_start + f)
    heads = np.array([mw[:3, :3] @ np.array(pb.head) + mw[:3, 3] for pb in arm.pose.bones])
    size = float(np.linalg.norm(rig.heads.max(0) - rig.heads.min(0)))
    assert np.abs(heads - motion.heads[f]).max() < 1e-4 * size
    assert np.abs(heads - auto.heads[f]).max() > 1e-3 * size
    # the paws stay planted on the ground while in contact
    leg = hip_to_paw_length(motion.kirin.rest_joints)
    slip_mean, slip_max, height = (100 * e / leg for e in _paw_contact_errors(arm, motion, rig, scene.frame_start))
    print(f"{species}: {motion.contact_runs()} paw contacts; slip {slip_mean:.2f} % (max {slip_max:.2f} %), height "
          f"off the floor at most {height:.2f} % of leg length")
    assert motion.contact_runs() >= 4 and slip_mean < 1.0 and slip_max < 3.0 and height < 3.0


@needs_quaternius
def test_export_the_users_rig_with_its_kirin_take(addon, walk, tmp_path):
    """The Export panel writes the user's own rig once a Kirin take is baked onto it (before, it asked for a Kirin
    rig): its own bone names and the take, read back from the GLB; a ground bone, which goes above a Kirin rig's
    root, is refused in one sentence with nothing written."""
    take = _kirin_take(walk)
    arm = RR.import_rig_file(data_dir() / "Horse.glb")
    names0 = sorted(b.name for b in arm.data.bones)
    _select(arm)
    assert not bpy.ops.kirin.export.poll()                 # no bone map yet: not a rig Kirin has touched
    assert bpy.ops.kirin.map_bones() == {"FINISHED"}
    arm.data.kirin_bone_map.bake_source, arm.data.kirin_bone_map.bake_take = "TAKE", take.name
    assert bpy.ops.kirin.bake_onto_rig() == {"FINISHED"}
    mesh = RR.skinned_meshes(arm)[0]
    _select(mesh)                                          # its mesh selected means the rig, as elsewhere
    props = bpy.context.scene.kirin
    out = tmp_path / "horse_walk.glb"
    props.export_format, props.export_path, props.export_ground = "GLB", str(out), "root_motion"
    assert bpy.ops.kirin.export.poll()
    with pytest.raises(RuntimeError, match="your own rig"):
        bpy.ops.kirin.export()
    assert not out.exists()
    props.export_ground, props.export_bone_names = "none", "blender"
    assert bpy.ops.kirin.export() == {"FINISHED"}
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=str(out))
    back = next(o for o in bpy.data.objects if o.type == "ARMATURE")
    assert sorted(b.name for b in back.data.bones) == names0      # the rig's own names (not SMAL's, not renamed)
    assert any(a.name.startswith(f"walk_s0_") for a in bpy.data.actions)
    assert [o for o in bpy.data.objects if o.type == "MESH" and len(o.vertex_groups)]


@needs_quaternius
def test_bake_a_motion_file_leaves_the_scene_as_it_was(addon, walk, tmp_path):
    """A motion file as the source: an animated GLB (the husky's own Walk) is imported only to be read."""
    arm = RR.import_rig_file(data_dir() / "Horse.glb")
    mesh = RR.skinned_meshes(arm)[0]
    _select(mesh)                                          # the mesh selected: the armature deforming it is meant
    assert bpy.ops.kirin.map_bones() == {"FINISHED"}
    assert user_rig.has_bone_map(arm)
    objects, actions = set(bpy.data.objects), {a.name for a in bpy.data.actions}
    settings = arm.data.kirin_bone_map
    settings.bake_source, settings.bake_file = "FILE", str(walk.save(tmp_path / "walk.npz"))
    assert bpy.ops.kirin.bake_onto_rig() == {"FINISHED"}
    assert arm.animation_data.action.name == f"walk_{arm.name}"
    settings.bake_file = str(data_dir() / "Husky.glb")
    frame = bpy.context.scene.frame_current
    assert bpy.ops.kirin.bake_onto_rig() == {"FINISHED"}
    new = {a.name for a in bpy.data.actions} - actions
    assert set(bpy.data.objects) == objects and f"Walk_{arm.name}" in new and f"walk_{arm.name}" in new
    assert all(a.endswith(arm.name) for a in new) and bpy.context.view_layer.objects.active == mesh
    assert bpy.context.scene.frame_current == frame


def test_rigify_metarigs(addon, walk):
    """Blender's bundled Rigify metarigs: the horse is mapped and baked onto; the human is refused as a biped."""
    take = _kirin_take(walk)
    human = rigify_metarig("human")
    _select(human)
    with pytest.raises(RuntimeError, match="biped"):
        bpy.ops.kirin.map_bones()
    assert not len(human.data.kirin_bone_map.joints)
    arm = rigify_metarig("horse")
    arm.location.x = 5.0                                       # (not at the origin: world space throughout)
    bpy.context.view_layer.update()
    _select(arm)
    names0, rest0, _ = _rest_state(arm)
    assert bpy.ops.kirin.map_bones() == {"FINISHED"}
    assert user_rig.stored_joints(arm)["LLeg1"] == "upper_arm.L"
    arm.data.kirin_bone_map.bake_take = take.name
    assert bpy.ops.kirin.bake_onto_rig() == {"FINISHED"}
    names1, rest1, _ = _rest_state(arm)
    assert names1 == names0 and np.abs(rest1 - rest0).max() < 1e-6
    rig = user_rig.rig_skeleton(arm)
    scene = bpy.context.scene
    clip = resample(takes.take_clip(take), scene.render.fps / scene.render.fps_base)
    motion = clip_onto_rig(clip, rig, user_rig.stored_bone_map(arm, rig))
    leg = hip_to_paw_length(motion.kirin.rest_joints)
    slip_mean, slip_max, height = (100 * e / leg for e in _paw_contact_errors(arm, motion, rig, scene.frame_start))
    print(f"\nRigify horse: {len(user_rig.stored_bone_map(arm).mapped())}/35 mapped; slip {slip_mean:.2f} % "
          f"(max {slip_max:.2f} %), height {height:.2f} % of leg length")
    assert slip_mean < 1.0 and slip_max < 3.0 and height < 3.0


def _still_rig(tmp_path):
    """A rigged GLB without animation (the Rigify wolf metarig, exported), the open file left as it was."""
    import addon_utils
    snap = set(bpy.data.objects)
    active = bpy.context.view_layer.objects.active
    addon_utils.enable("rigify", default_set=True)
    bpy.ops.object.armature_wolf_metarig_add()
    new = bpy.context.object
    path = tmp_path / "still.glb"
    for o in bpy.context.view_layer.objects:
        o.select_set(o == new)
    bpy.ops.export_scene.gltf(filepath=str(path), export_format="GLB", export_animations=False, use_selection=True)
    bpy.data.objects.remove(new)
    assert set(bpy.data.objects) == snap
    _select(active)
    return path


def test_bad_input_one_sentence_nothing_changed(addon, walk):
    # a cube: not an armature
    bpy.ops.mesh.primitive_cube_add()
    _select(bpy.context.object)
    for op in (bpy.ops.kirin.map_bones, bpy.ops.kirin.bake_onto_rig):
        with pytest.raises(RuntimeError, match="Select your own rigged quadruped"):
            op()
    # a Kirin rig: its bones are the joints already
    take = _kirin_take(walk)
    kirin_arm = bpy.data.objects["KirinHorse"]
    _select(kirin_arm)
    with pytest.raises(RuntimeError, match="is a Kirin rig"):
        bpy.ops.kirin.map_bones()
    # a rig whose legs cannot be found: nothing stored
    arm = chain_armature(6)
    _select(arm)
    with pytest.raises(RuntimeError, match=r"legs cannot be found|needs legs") as err:
        bpy.ops.kirin.map_bones()
    assert str(err.value).strip().count("\n") == 0
    assert not user_rig.has_bone_map(arm) and not len(arm.data.kirin_bone_map.joints)
    with pytest.raises(RuntimeError, match="no bone map yet"):
        bpy.ops.kirin.bake_onto_rig()
    assert take.name in bpy.data.actions


@needs_quaternius
def test_a_map_missing_a_leg_bone_is_refused(addon, walk, tmp_path):
    take = _kirin_take(walk)
    arm = RR.import_rig_file(data_dir() / "Horse.glb")
    _select(arm)
    assert bpy.ops.kirin.map_bones() == {"FINISHED"}
    settings = arm.data.kirin_bone_map
    settings.bake_take = take.name
    for row in settings.joints:
        if row.joint in ("LLegBack1",):
            row.bone = ""
    actions, active = {a.name for a in bpy.data.actions}, arm.animation_data.action
    with pytest.raises(RuntimeError, match="does not cover the legs") as err:
        bpy.ops.kirin.bake_onto_rig()
    assert "hind left leg" in str(err.value)
    assert {a.name for a in bpy.data.actions} == actions and arm.animation_data.action == active
    # a bone the rig does not have (typed by a script), a take that is not Kirin's: one sentence each
    settings.joints[0].bone, settings.bake_take = "NoSuchBone", take.name
    settings.joints["LLegBack1"].bone = settings.joints["LLegBack1"].auto
    with pytest.raises(RuntimeError, match="names the bone 'NoSuchBone', which the armature"):
        bpy.ops.kirin.bake_onto_rig()
    bpy.ops.kirin.bone_map_reset()
    assert user_rig.edited_joints(arm) == [] and settings.source == "auto"
    # motion files that are none: missing, of another kind, a rig without animation
    objects = set(bpy.data.objects)
    settings.bake_source = "FILE"
    (tmp_path / "notes.txt").write_text("a horse walks")
    for path, said in ((tmp_path / "none.bvh", r"The motion file .*none.bvh does not exist"),
                       (tmp_path / "notes.txt", "The motion file notes.txt is not a Kirin clip"),
                       (_still_rig(tmp_path), "The motion file still.glb has no animation")):
        settings.bake_file = str(path)
        with pytest.raises(RuntimeError, match=said):
            bpy.ops.kirin.bake_onto_rig()
    assert set(bpy.data.objects) == objects and {a.name for a in bpy.data.actions} == actions
    settings.bake_source = "TAKE"
    settings.bake_take = active.name                              # the file's own clip, not a Kirin take
    with pytest.raises(RuntimeError, match="is not a Kirin take"):
        bpy.ops.kirin.bake_onto_rig()
    assert {a.name for a in bpy.data.actions} == actions


def test_registered_and_unregistered_with_the_add_on():
    kirin_addon.register()
    try:
        assert hasattr(bpy.types.Armature, "kirin_bone_map")
        assert all(hasattr(bpy.types, c) for c in ("KIRIN_OT_map_bones", "KIRIN_OT_bone_map_reset",
                                                   "KIRIN_OT_bake_onto_rig", "KIRIN_PT_user_rig", "KIRIN_PT_bone_map"))
    finally:
        kirin_addon.unregister()
    assert not hasattr(bpy.types.Armature, "kirin_bone_map") and not hasattr(bpy.types, "KIRIN_OT_map_bones")
