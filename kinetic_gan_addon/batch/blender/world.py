"""The world of EEVEE and Cycles renders: one of the HDRIs Blender ships, turned and scaled per
clip (``plan.Lighting.hdri*``). Workbench keeps its plain background (``compat.render.set_world_color``)."""

import math
from pathlib import Path

import bpy

HDRI_SUBFOLDER = "studiolights/world"


def hdri_path(name: str) -> Path:
    """``<Blender datafiles>/studiolights/world/<name>.exr``; an error names what is missing."""
    folder = bpy.utils.system_resource("DATAFILES", path=HDRI_SUBFOLDER)
    path = Path(folder) / f"{name}.exr" if folder else None
    if path is None or not path.is_file():
        raise FileNotFoundError(f"this Blender has no world HDRI {name!r} in {folder!r}")
    return path


def use_hdri(world, name: str, strength: float, rotation_deg: float) -> None:
    """Light and back the scene with HDRI ``name``: Texture Coordinate (Generated) → Mapping
    (turned about Z) → Environment Texture → Background (``strength``)."""
    if world.node_tree is None:  # 4.x makes a world without nodes until use_nodes is set
        world.use_nodes = True
    nodes, links = world.node_tree.nodes, world.node_tree.links
    background = next(n for n in nodes if n.type == "BACKGROUND")
    env = nodes.get("KGAN_HDRI")
    if env is None:
        coords = nodes.new("ShaderNodeTexCoord")
        mapping = nodes.new("ShaderNodeMapping")
        mapping.name = "KGAN_Mapping"
        env = nodes.new("ShaderNodeTexEnvironment")
        env.name = "KGAN_HDRI"
        links.new(coords.outputs["Generated"], mapping.inputs["Vector"])
        links.new(mapping.outputs["Vector"], env.inputs["Vector"])
        links.new(env.outputs["Color"], background.inputs["Color"])
    image = bpy.data.images.load(str(hdri_path(name)), check_existing=True)
    env.image = image
    nodes["KGAN_Mapping"].inputs["Rotation"].default_value = (0.0, 0.0, math.radians(rotation_deg))
    background.inputs["Strength"].default_value = strength
