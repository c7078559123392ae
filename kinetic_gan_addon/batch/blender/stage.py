"""The Blender scene of a batch run: built once per process, re-posed and re-lit per clip (bpy).

One :class:`Stage` holds the character, the floor, one camera object per spec camera and the
sun. The default character is the reference rig with the procedural body (:mod:`.body`), whose
mesh, shape and colours (:mod:`.appearance`) are made anew for every clip from the spec's seed
and the clip's name. :meth:`Stage.pose` gives the character a clip's motion; :meth:`Stage.light` applies a
clip's lighting and background; :meth:`Stage.render_view` renders one camera's video.
"""

import contextlib
import math
import os
import sys
import time
from pathlib import Path

import bpy
import numpy as np
from mathutils import Matrix, Vector

from ... import bridge, scene
from ...compat import actions
from ...compat import render as compat_render
from ...deps import rigs
from ..core import appearance as dressing
from ..core import body as bodies
from ..core import pose as posing
from ..core.cameras import blender_matrix_world
from ..core.plan import FLOOR_CELL
from ..core.spec import Spec, SpecError
from . import world as worlds

MANNEQUIN_RGBA = (0.8, 0.55, 0.35, 1.0)
FLOOR_RGBA = (0.55, 0.55, 0.55, 1.0)
FLOOR_GRID = 120  # cells a side of a patterned floor (24 m of FLOOR_CELL = 0.2 m cells)
ACTION_PREFIX = "KGAN_batch_"
BODY_COLORS = "KGAN_Colors"  # the colour attribute of the body (and the floor, for Workbench)


class Stage:
    def __init__(self, spec: Spec, engine: str):
        """Reset Blender to an empty factory scene and build the spec's scene in it.

        :param engine: the engine to use (spec naming), after the GL fallback.
        """
        self.spec = spec
        self.engine = engine
        bpy.ops.wm.read_factory_settings(use_empty=True)
        self.scene = bpy.context.scene
        self._setup_render()
        # "plain": one grey quad; else a grid of cells coloured per clip (pattern_floor)
        self.floor_pattern = spec.lighting.floor_kind(spec.render.engine)
        self.floor = self._add_floor() if spec.lighting.floor else None
        self.body = None  # the procedural body's mesh object (kind "body")
        self.built = None
        character = spec.character
        if character.blend is None and character.kind == "body":
            self.character = scene.add_reference_rig(
                self.scene, name="KGAN_Mannequin", mannequin=False
            )
            self.character_info = {"kind": "body", "preset": scene.REFERENCE_PRESET}
            self._ref = self._reference_arrays()
            self._keys = None
            self.body = self._add_body_object()
        elif character.blend is None:
            self.character = scene.add_reference_rig(self.scene, name="KGAN_Mannequin")
            self.character_info = {"kind": "mannequin", "preset": scene.REFERENCE_PRESET}
            skin = compat_render.flat_material("KGAN_Mannequin", MANNEQUIN_RGBA)
            for child in self.character.children:
                child.color = MANNEQUIN_RGBA
                if child.type == "MESH":
                    child.data.materials.append(skin)
            self._ref = self._reference_arrays()
            self._keys = None  # (frames, channels, fcurves) of the mannequin's action
        else:
            self.character = self._append_character()
            self._rest = bridge.rig_rest(self.character)
            if character.preset == "auto":
                try:
                    self.preset = rigs.auto_map(self._rest.names, self._rest.parents, self._rest)
                except rigs.RigError as exc:  # not a humanoid, or a broken hierarchy
                    raise SpecError(
                        f"{spec.path}: character.armature {character.armature!r} in "
                        f"{spec.resolved_path(character.blend)}: {exc}; give character.preset"
                    ) from exc
            else:
                try:
                    self.preset = rigs.load_preset(self._preset_arg(character.preset))
                except (OSError, ValueError) as exc:
                    raise SpecError(f"{spec.path}: character.preset: {exc}") from exc
            self.character_info = {
                "kind": "blend",
                "blend": str(spec.resolved_path(character.blend)),
                "armature": character.armature,
                "preset": character.preset,
                "bones": list(self._rest.names),
            }
        self.cameras = [self._add_camera(i) for i in range(len(spec.cameras))]
        self.sun = self._add_sun()
        self.boxes = []  # [occluders]: a pool of box objects, grown on demand, kept between clips
        self._box_material = None
        self.render_seconds = 0.0  # time spent inside the engine's render calls

    # -- set-up ------------------------------------------------------------------------------
    def _setup_render(self):
        sc, spec, motion = self.scene, self.spec, self.spec.motion
        compat_render.set_engine(sc, self.engine, spec.render.samples)
        sc.render.resolution_x, sc.render.resolution_y = spec.render.resolution
        sc.render.resolution_percentage = 100
        sc.render.pixel_aspect_x = sc.render.pixel_aspect_y = 1.0
        fps = int(round(motion.fps))
        sc.render.fps, sc.render.fps_base = fps, fps / motion.fps
        sc.frame_start, sc.frame_end = 1, motion.frames
        sc.render.use_file_extension = True
        # Workbench shows the colours as they are; lit renders need a film-like curve, else a
        # sunlit floor clips to white (AgX: Blender's default since 4.0)
        lit = self.engine != compat_render.WORKBENCH
        sc.view_settings.view_transform = "AgX" if lit else "Standard"
        compat_render.disable_stamps(sc)
        world = bpy.data.worlds.new("KGAN_World")
        sc.world = world
        if self.engine == compat_render.WORKBENCH:
            shading = sc.display.shading
            shading.light = "STUDIO"
            shading.color_type = (
                "MATERIAL"
                if spec.character.blend is not None
                else "VERTEX"
                if spec.character.kind == "body"
                else "OBJECT"
            )
            shading.show_shadows = False
        self._set_output_video()

    def _set_output_video(self):
        if self.spec.outputs.video == "png":
            compat_render.set_output_png(self.scene)
        else:
            compat_render.set_output_video_h264(self.scene)

    def _add_floor(self):
        mesh = bpy.data.meshes.new("KGAN_Floor")
        if self.floor_pattern == "plain":
            s = 20.0
            mesh.from_pydata([(-s, -s, 0), (s, -s, 0), (s, s, 0), (-s, s, 0)], [], [(0, 1, 2, 3)])
            mesh.materials.append(compat_render.flat_material("KGAN_Floor", FLOOR_RGBA))
            colours = mesh.color_attributes.new(BODY_COLORS, "FLOAT_COLOR", "POINT")
            colours.data.foreach_set("color", np.tile(FLOOR_RGBA, 4).astype(np.float32))
        else:  # a grid of FLOOR_CELL cells, coloured per clip (pattern_floor)
            n, c = FLOOR_GRID, FLOOR_CELL
            ticks = (np.arange(n + 1) - n / 2) * c
            xs, ys = np.meshgrid(ticks, ticks, indexing="ij")
            verts = np.stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)], 1)
            i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
            a = (i * (n + 1) + j).ravel()
            faces = np.stack([a, a + n + 1, a + n + 2, a + 1], 1)
            mesh.from_pydata(verts.tolist(), [], faces.tolist())
            mesh.materials.append(body_material("KGAN_Floor"))
            colours = mesh.color_attributes.new(BODY_COLORS, "FLOAT_COLOR", "CORNER")
            centres = np.stack([(i.ravel() + 0.5 - n / 2) * c, (j.ravel() + 0.5 - n / 2) * c], 1)
            self._floor_cells = centres
        mesh.color_attributes.active_color = colours
        obj = bpy.data.objects.new("KGAN_Floor", mesh)
        obj.color = FLOOR_RGBA
        self.scene.collection.objects.link(obj)
        return obj

    def _add_camera(self, i: int):
        cam = self.spec.cameras[i]
        data = bpy.data.cameras.new(f"KGAN_C{i + 1:03d}")
        data.sensor_fit = "HORIZONTAL"
        data.sensor_width = cam.sensor_width
        data.lens = cam.focal_length
        data.shift_x = data.shift_y = 0.0
        data.clip_start, data.clip_end = 0.05, 200.0
        obj = bpy.data.objects.new(data.name, data)
        self.scene.collection.objects.link(obj)
        return obj

    def _add_sun(self):
        data = bpy.data.lights.new("KGAN_Sun", "SUN")
        obj = bpy.data.objects.new("KGAN_Sun", data)
        self.scene.collection.objects.link(obj)
        return obj

    def _append_character(self):
        path = str(self.spec.resolved_path(self.spec.character.blend))
        name = self.spec.character.armature
        try:
            with bpy.data.libraries.load(path, link=False) as (src, dst):
                if name not in src.objects:
                    raise SpecError(
                        f"{self.spec.path}: character.armature: {path} has no object {name!r} "
                        f"(objects: {', '.join(src.objects[:20])})"
                    )
                dst.objects = list(src.objects)
        except OSError as exc:
            raise SpecError(
                f"{self.spec.path}: character.blend: cannot read {path}: {exc}"
            ) from exc
        arm = next(o for o in dst.objects if o is not None and o.name == name)
        if arm.type != "ARMATURE":
            raise SpecError(
                f"{self.spec.path}: character.armature: {name!r} is a {arm.type}, not an armature"
            )
        for obj in dst.objects:
            if obj is None:
                continue
            uses = (
                obj is arm
                or obj.parent is arm
                or any(
                    m.type == "ARMATURE" and m.object is arm for m in getattr(obj, "modifiers", [])
                )
            )
            if uses:
                self.scene.collection.objects.link(obj)
            else:
                bpy.data.objects.remove(obj)
        arm.animation_data_clear()
        return arm

    def _add_body_object(self):
        """The body's object: parented to the rig, deformed by it; its mesh is made per clip."""
        mesh = bpy.data.meshes.new("KGAN_Body")
        obj = bpy.data.objects.new("KGAN_Body", mesh)
        self.scene.collection.objects.link(obj)
        obj.parent = self.character
        modifier = obj.modifiers.new("Armature", "ARMATURE")
        modifier.object = self.character
        self._body_material = body_material("KGAN_Body")
        return obj

    def _dress(self, name: str, joints: np.ndarray) -> None:
        """A new body mesh for the clip: shape and appearance drawn from the spec's seed and the
        clip's name, built on the rig's rest pose, skinned and painted; the drawn values go into
        ``character_info`` (labels.json)."""
        bone_names, _, rest, lengths = self._ref
        rest_j = posing.rest_joints(bone_names, rest, lengths)
        inv = np.linalg.inv(np.array(self.character.matrix_world, dtype=np.float64))
        local = joints @ inv[:3, :3].T + inv[:3, 3]
        rng = dressing.clip_rng(self.spec.motion.seed, name)
        shape = bodies.draw_shape(rng)
        look = dressing.draw(rng)
        dirs = {b: rest[i, :3, 1] for i, b in enumerate(bone_names)}
        built = bodies.build(rest_j, bone_names, dirs, shape, bodies.bone_scales(local, rest_j))
        colours = dressing.vertex_colors(built, rest_j, look, shape["bottoms"])
        old = self.body.data
        self.body.data = body_mesh("KGAN_Body", built, colours, self._body_material)
        bpy.data.meshes.remove(old)
        set_weights(self.body, built)
        self.built = built  # the clip's body (rest vertices, parts, weights)
        self.character_info = {
            "kind": "body",
            "preset": scene.REFERENCE_PRESET,
            "shape": shape,
            "appearance": look,
            "measured": bodies.measure(joints),
        }

    def _preset_arg(self, preset: str):
        """A built-in preset name, or a preset file relative to the spec."""
        if preset in rigs.builtin_presets():
            return preset
        return str(self.spec.resolved_path(preset))

    def _reference_arrays(self):
        names, parents, rest = bridge.rest_arrays(self.character)
        lengths = np.array([b.length for b in self.character.data.bones])
        return names, parents, rest, lengths

    # -- per clip ----------------------------------------------------------------------------
    def pose(self, name: str, joints: np.ndarray, fps: float) -> np.ndarray | None:
        """Animate the character with (T, 25, 3) world joints (frames 1…T) in a new action,
        removing the previous clip's; returns the user rig's (T, B, 3) world bone heads (None
        for the mannequin, whose bones lie on the joints themselves)."""
        if self.spec.character.blend is None:
            if self.body is not None:
                self._dress(name, joints)
            self._pose_mannequin(name, joints)
            return None
        old = actions.active_action(self.character)
        rig_joints = self._pose_user(name, joints, fps)
        if old is not None:
            bpy.data.actions.remove(old)
        return rig_joints

    def _pose_mannequin(self, name: str, joints: np.ndarray) -> None:
        """Key every bone on its segment. The mannequin keeps one action whose keys are
        overwritten clip by clip (a new action per clip costs Blender a relations rebuild)."""
        arm = self.character
        bone_names, parents, rest, lengths = self._ref
        inv = np.linalg.inv(np.array(arm.matrix_world, dtype=np.float64))
        target = posing.target_pose(bone_names, rest, lengths, joints @ inv[:3, :3].T + inv[:3, 3])
        loc, quat, scale = posing.local_channels(rest, parents, target)
        curves = []  # (data path, index, group, values (T,))
        for b, bone in enumerate(bone_names):
            for prop, values in (
                ("location", loc[:, b]),
                ("rotation_quaternion", quat[:, b]),
                ("scale", np.repeat(scale[:, b, None], 3, axis=1)),
            ):
                path = bridge.bone_path(bone, prop)
                curves += [(path, i, bone, values[:, i]) for i in range(values.shape[1])]
        frames = 1.0 + np.arange(len(joints), dtype=np.float64)
        fresh = self._keys is None or self._keys[0] != len(frames)
        if fresh:
            old = actions.active_action(arm)
            channels = actions.new_action(ACTION_PREFIX + "mannequin", "OBJECT", slot_name=arm.name)
            bridge.use_quaternions(arm, bone_names)
            fcurves = [channels.new_fcurve(path, i, group=g) for path, i, g, _ in curves]
            self._keys = (len(frames), channels, fcurves)
        _, channels, fcurves = self._keys
        for fcurve, (_, _, _, values) in zip(fcurves, curves, strict=True):
            _write_keys(fcurve, frames, values, add=fresh)
        if fresh:
            actions.assign_action(arm, channels)
            if old is not None:
                bpy.data.actions.remove(old)
        channels.action.update_tag()

    def _pose_user(self, name: str, joints: np.ndarray, fps: float) -> np.ndarray:
        arm = self.character
        world = np.array(arm.matrix_world, dtype=np.float64)
        inv = np.linalg.inv(world)
        local = joints @ inv[:3, :3].T + inv[:3, 3]
        result = rigs.retarget(local, self._rest, self.preset, fps=fps)
        scene.apply_motion(arm, result, ACTION_PREFIX + name)
        heads, _ = rigs.pose_heads_tails(
            self._rest, result.rotations, result.root_location, result.root_bone
        )
        return heads @ world[:3, :3].T + world[:3, 3]

    def _add_box(self, i: int):
        """A unit box (corners at ±1) with the colour attribute and material of the body."""
        mesh = bpy.data.meshes.new(f"KGAN_Occluder{i}")
        corners = [(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]
        quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
        mesh.from_pydata(corners, [], quads)
        if self._box_material is None:
            self._box_material = body_material("KGAN_Occluder")
        mesh.materials.append(self._box_material)
        colours = mesh.color_attributes.new(BODY_COLORS, "FLOAT_COLOR", "POINT")
        mesh.color_attributes.active_color = colours
        obj = bpy.data.objects.new(f"KGAN_Occluder{i}", mesh)
        self.scene.collection.objects.link(obj)
        return obj

    def place_occluders(self, occluders, root) -> None:
        """Stand the clip's boxes (:class:`..core.plan.Occluder`) around the mean root position
        ``root (3,)`` and hide the pool's other boxes."""
        while len(self.boxes) < len(occluders):
            self.boxes.append(self._add_box(len(self.boxes)))
        for i, obj in enumerate(self.boxes):
            obj.hide_render = obj.hide_viewport = i >= len(occluders)
            if i >= len(occluders):
                continue
            o = occluders[i]
            w, d, h = o.size
            x, y, _ = o.centre(root)
            obj.location = (x, y, h / 2)
            obj.rotation_euler = (0.0, 0.0, math.radians(o.azimuth + o.yaw))
            obj.scale = (w / 2, d / 2, h / 2)
            rgba = (*o.rgb, 1.0)
            obj.color = rgba
            colours = obj.data.color_attributes[BODY_COLORS]
            colours.data.foreach_set("color", np.tile(rgba, 8).astype(np.float32))

    def pattern_floor(self, floor) -> None:
        """Colour the grid floor's cells with the clip's :class:`..core.plan.Floor`."""
        if self.floor is None or self.floor_pattern == "plain":
            return
        rgb = floor.cell_colours(self._floor_cells)
        rgba = np.concatenate([rgb, np.ones((len(rgb), 1))], 1)
        corners = np.repeat(rgba, 4, axis=0).astype(np.float32)  # four corners per cell, in order
        self.floor.data.color_attributes[BODY_COLORS].data.foreach_set("color", corners.ravel())
        self.floor.data.update()

    def light(self, lighting) -> None:
        sc = self.scene
        hdri = lighting.hdri_for(self.engine)
        if hdri:
            worlds.use_hdri(sc.world, hdri, lighting.hdri_strength, lighting.hdri_rotation)
        else:
            compat_render.set_world_color(sc.world, lighting.background)
        az, el = math.radians(lighting.sun_azimuth), math.radians(lighting.sun_elevation)
        towards = -Vector((math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)))
        self.sun.rotation_mode = "QUATERNION"
        self.sun.rotation_quaternion = towards.to_track_quat("-Z", "Y")
        self.sun.data.energy = lighting.sun_strength
        self.sun.data.color = lighting.sun_rgb
        if self.engine == compat_render.WORKBENCH:
            sc.display.shading.studiolight_rotate_z = math.atan2(math.sin(az), math.cos(az))

    def aim(self, index: int, extrinsic: np.ndarray, focal_length: float) -> None:
        """Place camera ``index``: one ``(4, 4)`` extrinsic, or ``(T, 4, 4)`` keyed on frames
        1..T for a moving camera (an earlier clip's camera keys are removed first)."""
        cam = self.cameras[index]
        cam.data.lens = focal_length
        if cam.animation_data is not None:
            action = cam.animation_data.action
            cam.animation_data_clear()
            if action is not None and action.users == 0:
                bpy.data.actions.remove(action)
        ext = np.asarray(extrinsic, dtype=np.float64)
        if ext.ndim == 2:
            cam.matrix_world = Matrix(blender_matrix_world(ext).tolist())
            return
        for t, e in enumerate(ext):
            cam.matrix_world = Matrix(blender_matrix_world(e).tolist())
            cam.keyframe_insert("location", frame=t + 1)
            cam.keyframe_insert("rotation_euler", frame=t + 1)

    def trace(self, writer) -> None:
        """Hand every frame's evaluated triangles to a :class:`.channels.ChannelWriter` (masks,
        depth, visibility), frame by frame."""
        from .scene_mesh import scene_triangles

        sc = self.scene
        for t in range(len(writer.joints)):
            sc.frame_set(sc.frame_start + t)
            writer.add_frame(t, *scene_triangles(sc, self.character, self.floor))

    def render_view(self, index: int, stage_dir: Path, sample: str) -> list[Path]:
        """Render camera ``index`` over the clip into ``stage_dir``; returns the files."""
        sc = self.scene
        sc.camera = self.cameras[index]
        if self.spec.outputs.video == "png":
            folder = stage_dir / sample
            folder.mkdir()
            sc.render.filepath = str(folder / "######")
        else:
            sc.render.filepath = str(stage_dir / f"{sample}_")
        start = time.perf_counter()
        with quiet_stdout(), compat_render.one_encoder_thread():
            bpy.ops.render.render(animation=True, scene=sc.name)
        self.render_seconds += time.perf_counter() - start
        if self.spec.outputs.video == "png":
            return sorted(folder.glob("*.png"))
        # Blender appends the frame range to the name. Listed, not globbed: fnmatch keeps every
        # pattern it compiles (up to 32,768, about 1 KB each), and each sample's is new.
        made = [
            str(f)
            for f in stage_dir.iterdir()
            if f.name.startswith(f"{sample}_") and f.name.endswith(".mp4")
        ]
        if len(made) != 1:
            raise RuntimeError(f"expected one video for {sample} in {stage_dir}, found {made}")
        final = stage_dir / f"{sample}.mp4"
        os.replace(made[0], final)
        return [final]

    def render_still(self, index: int, path: Path) -> np.ndarray:
        """Render frame 1 of camera ``index`` to ``path`` (PNG) and return it as (H, W, 3) uint8."""
        sc = self.scene
        sc.camera = self.cameras[index]
        sc.frame_set(sc.frame_start)
        compat_render.set_output_png(sc)
        sc.render.filepath = str(path)
        try:
            with quiet_stdout():
                bpy.ops.render.render(write_still=True, scene=sc.name)
        finally:
            self._set_output_video()
        return first_frame(path)


def body_material(name: str):
    """Base colour from the body's colour attribute (EEVEE, Cycles; Workbench shows the
    attribute itself)."""
    mat = compat_render.flat_material(name, (0.8, 0.8, 0.8, 1.0))
    nodes = mat.node_tree.nodes
    bsdf = next(n for n in nodes if n.type == "BSDF_PRINCIPLED")
    attr = nodes.new("ShaderNodeVertexColor")
    attr.layer_name = BODY_COLORS
    mat.node_tree.links.new(attr.outputs["Color"], bsdf.inputs["Base Color"])
    bsdf.inputs["Roughness"].default_value = 0.65
    return mat


def body_mesh(name: str, built, colours: np.ndarray, material):
    """A mesh of ``built`` (a :class:`.body.Body`) with smooth faces and vertex colours."""
    verts = np.ascontiguousarray(built.vertices, dtype=np.float32)
    faces = np.ascontiguousarray(built.faces, dtype=np.int32)
    mesh = bpy.data.meshes.new(name)
    mesh.vertices.add(len(verts))
    mesh.vertices.foreach_set("co", verts.ravel())
    mesh.loops.add(faces.size)
    mesh.loops.foreach_set("vertex_index", faces.ravel())
    mesh.polygons.add(len(faces))
    mesh.polygons.foreach_set("loop_start", np.arange(0, faces.size, 4, dtype=np.int32))
    mesh.update()
    mesh.polygons.foreach_set("use_smooth", np.ones(len(faces), dtype=bool))
    attr = mesh.color_attributes.new(BODY_COLORS, "FLOAT_COLOR", "POINT")
    attr.data.foreach_set("color", np.ascontiguousarray(colours, dtype=np.float32).ravel())
    mesh.color_attributes.active_color = attr
    mesh.materials.append(material)
    mesh.update()
    return mesh


WEIGHT_STEPS = 1024  # weights are set in steps of 1/1024 (Blender normalises each vertex's sum)


def set_weights(obj, built) -> None:
    """One vertex group per bone with the body's weights (rounded to :data:`WEIGHT_STEPS`)."""
    obj.vertex_groups.clear()
    q = np.round(built.weights * WEIGHT_STEPS).astype(np.int64)
    for b, bone in enumerate(built.bones):
        group = obj.vertex_groups.new(name=bone)
        col = q[:, b]
        for level in np.unique(col[col > 0]):
            group.add(np.flatnonzero(col == level).tolist(), level / WEIGHT_STEPS, "REPLACE")


def first_frame(path: Path) -> np.ndarray:
    """Frame 1 of a rendered video or image file, as (H, W, 3) uint8 (Blender decodes it)."""
    img = bpy.data.images.load(str(path))
    try:
        w, h = img.size
        px = np.empty(w * h * 4, dtype=np.float32)
        img.pixels.foreach_get(px)
    finally:
        bpy.data.images.remove(img)
    rgb = px.reshape(h, w, 4)[::-1, :, :3]
    return np.clip(np.round(rgb * 255.0), 0, 255).astype(np.uint8)


@contextlib.contextmanager
def quiet_stdout():
    """Send what Blender's renderer prints per frame (to file descriptor 1) to /dev/null."""
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


def _write_keys(fcurve, frames: np.ndarray, values: np.ndarray, add: bool = True) -> None:
    """Set one key per frame, linear; ``add``: create the keys (else overwrite existing ones)."""
    n = len(frames)
    co = np.empty((n, 2), dtype=np.float32)
    co[:, 0], co[:, 1] = frames, values
    points = fcurve.keyframe_points
    if add:
        points.add(n)
    points.foreach_set("co", co.ravel())
    points.foreach_set("interpolation", np.full(n, bridge.INTERPOLATION["LINEAR"], dtype=np.int32))
    fcurve.update()
