"""Small, cheap render set-ups shared by the demo and the presets picture: Cycles on the CPU, a ground plane, a sun,
a camera that frames given points, simple materials, and mesh proxies that draw a skeleton.

Renders are written atomically (``kirin_core.fileio.atomic_path``).
"""
from __future__ import annotations

import math
from pathlib import Path

import bpy
import numpy as np

from kirin_core import fileio as _fileio


def setup_cycles(scene=None, width: int = 480, height: int = 320, samples: int = 16, threads: int = 2,
                 denoise: bool = False) -> None:
    scene = scene or bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_adaptive_sampling = True
    scene.cycles.use_denoising = denoise
    scene.cycles.max_bounces = 4
    scene.cycles.diffuse_bounces = 2
    scene.cycles.glossy_bounces = 1
    scene.cycles.transmission_bounces = 2
    scene.cycles.transparent_max_bounces = 8
    scene.cycles.caustics_reflective = False
    scene.cycles.caustics_refractive = False
    scene.render.threads_mode = "FIXED"
    scene.render.threads = max(1, threads)
    scene.render.resolution_x = width
    scene.render.resolution_y = height
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = False
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_mode = "RGB"
    scene.view_settings.view_transform = "Standard"
    world = scene.world or bpy.data.worlds.new("World")
    scene.world = world
    world.use_nodes = True
    bg = world.node_tree.nodes.get("Background")
    if bg is not None:
        bg.inputs["Color"].default_value = (0.72, 0.78, 0.86, 1.0)
        bg.inputs["Strength"].default_value = 0.9


def material(name: str, color, roughness: float = 0.6, alpha: float = 1.0, emission: float = 0.0):
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    bsdf = mat.node_tree.nodes.get("Principled BSDF")
    bsdf.inputs["Base Color"].default_value = (*color[:3], 1.0)
    bsdf.inputs["Roughness"].default_value = roughness
    if alpha < 1.0:
        bsdf.inputs["Alpha"].default_value = alpha
        if hasattr(mat, "surface_render_method"):
            mat.surface_render_method = "BLENDED"
    if emission > 0:
        bsdf.inputs["Emission Color"].default_value = (*color[:3], 1.0)
        bsdf.inputs["Emission Strength"].default_value = emission
    return mat


def assign_material(obj, mat) -> None:
    obj.data.materials.clear()
    obj.data.materials.append(mat)


def add_ground(size: float, z: float = 0.0, name: str = "Ground", color=(0.55, 0.55, 0.52)):
    from . import blender_io
    h = size / 2
    verts = np.array([[-h, -h, z], [h, -h, z], [h, h, z], [-h, h, z]])
    obj = blender_io.mesh_object_from_arrays(name, verts, np.array([[0, 1, 2], [0, 2, 3]]), smooth=False)
    assign_material(obj, material(f"{name}_mat", color, roughness=0.9))
    return obj


def add_sun(direction=(0.45, -0.6, -0.65), strength: float = 3.5, name: str = "Sun"):
    from mathutils import Vector
    light = bpy.data.lights.new(name, "SUN")
    light.energy = strength
    light.angle = math.radians(8.0)
    obj = bpy.data.objects.new(name, light)
    bpy.context.scene.collection.objects.link(obj)
    obj.rotation_euler = Vector(direction).normalized().to_track_quat("-Z", "Y").to_euler()
    return obj


def frame_camera(points: np.ndarray, view_dir=(1.0, -0.55, 0.32), margin: float = 1.12, lens: float = 50.0,
                 name: str = "Camera"):
    """A camera looking at ``points`` (N, 3) along ``-view_dir`` so they fill the frame; made the scene camera."""
    from mathutils import Vector
    scene = bpy.context.scene
    pts = np.asarray(points, dtype=np.float64)
    cam_data = bpy.data.cameras.new(name)
    cam_data.lens = lens
    cam_data.sensor_fit = "AUTO"
    cam = bpy.data.objects.new(name, cam_data)
    scene.collection.objects.link(cam)
    scene.camera = cam
    d = np.asarray(view_dir, dtype=np.float64)
    d /= np.linalg.norm(d)
    centre = (pts.min(0) + pts.max(0)) / 2
    rot = Vector(-d).to_track_quat("-Z", "Y")
    rmat = np.array(rot.to_matrix())
    # Fit in camera space: the projected half-extents against the horizontal and vertical half-angles.
    aspect = scene.render.resolution_x / scene.render.resolution_y
    half_w = math.atan(cam_data.sensor_width / (2 * lens)) if aspect >= 1 else math.atan(
        cam_data.sensor_width * aspect / (2 * lens))
    tan_w = math.tan(half_w)
    tan_h = tan_w / aspect
    local = (pts - centre) @ rmat                  # columns: camera X (right), Y (up), Z (back)
    dist = 0.0
    for p in local:
        # Distance along the view axis at which this point falls inside the frame.
        dist = max(dist, abs(p[0]) / tan_w + p[2], abs(p[1]) / tan_h + p[2])
    dist *= margin
    cam.location = Vector(centre + d * dist)
    cam.rotation_euler = rot.to_euler()
    cam_data.clip_start = max(1e-3, dist * 0.01)
    cam_data.clip_end = dist * 20
    return cam


def render_to(path: str | Path, overwrite: bool = False) -> Path:
    """Render the scene camera into ``path`` (PNG), atomically."""
    scene = bpy.context.scene
    with _fileio.atomic_path(path, overwrite=overwrite) as tmp:
        scene.render.filepath = str(tmp)
        scene.render.use_file_extension = False
        bpy.ops.render.render(write_still=True)
    return Path(path)


def skeleton_proxies(joints: np.ndarray, parents, radius: float, name: str = "Skeleton", color=(1.0, 0.45, 0.05)):
    """One mesh of thin cylinders (bones) and small spheres (joints): a skeleton that renders like geometry."""
    from . import blender_io
    joints = np.asarray(joints, dtype=np.float64)
    verts, faces = [], []

    def add(v, f):
        faces.append(np.asarray(f) + sum(len(x) for x in verts))
        verts.append(np.asarray(v))

    seg = 10
    ang = np.linspace(0, 2 * np.pi, seg, endpoint=False)
    for j, p in enumerate(parents):
        if p < 0:
            continue
        a, b = joints[p], joints[j]
        axis = b - a
        length = np.linalg.norm(axis)
        if length < 1e-9:
            continue
        axis /= length
        helper = np.array([0.0, 0.0, 1.0]) if abs(axis[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        u = np.cross(axis, helper)
        u /= np.linalg.norm(u)
        w = np.cross(axis, u)
        ring = radius * (np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * w)
        v = np.concatenate([a + ring, b + ring])
        f = []
        for k in range(seg):
            k2 = (k + 1) % seg
            f += [[k, k2, seg + k2], [k, seg + k2, seg + k]]
        add(v, f)
    # Joint spheres (UV spheres, 8 × 6).
    nu, nv = 8, 6
    th = np.linspace(0, np.pi, nv + 1)[1:-1]
    ph = np.linspace(0, 2 * np.pi, nu, endpoint=False)
    sph = np.concatenate([[[0, 0, 1]], np.stack([np.outer(np.sin(th), np.cos(ph)).ravel(),
                                                 np.outer(np.sin(th), np.sin(ph)).ravel(),
                                                 np.repeat(np.cos(th), nu)], 1), [[0, 0, -1]]])
    sf = [[0, 1 + k, 1 + (k + 1) % nu] for k in range(nu)]
    for r in range(nv - 2):
        for k in range(nu):
            a0, a1 = 1 + r * nu + k, 1 + r * nu + (k + 1) % nu
            sf += [[a0, a0 + nu, a1 + nu], [a0, a1 + nu, a1]]
    last = len(sph) - 1
    sf += [[last, 1 + (nv - 2) * nu + (k + 1) % nu, 1 + (nv - 2) * nu + k] for k in range(nu)]
    for j in range(len(joints)):
        add(joints[j] + sph * radius * 2.0, sf)
    obj = blender_io.mesh_object_from_arrays(name, np.concatenate(verts), np.concatenate(faces))
    assign_material(obj, material(f"{name}_mat", color, roughness=0.4, emission=0.6))
    return obj
