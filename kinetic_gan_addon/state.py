"""What the panel shows and which buttons work, computed from the context as plain data.

``draw()`` only lays out a :class:`PanelState`; operators' ``poll`` use the same functions, so
the headless tests cover all of it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from . import bridge, mapping, runtime
from .compat import actions
from .scene import is_reference_rig

NO_ARMATURE = "NO_ARMATURE"
NO_MAPPING = "NO_MAPPING"
MAPPED = "MAPPED"


@dataclass
class ModelState:
    ok: bool
    message: str  # what is loaded, or what to do
    class_names: list[str] = field(default_factory=list)
    fps: float = 0.0
    t_size: int = 0


@dataclass
class PanelState:
    model: ModelState
    target: str  # NO_ARMATURE, NO_MAPPING or MAPPED
    armature_name: str = ""
    is_reference: bool = False
    mapping_label: str = ""
    confidence: float = 0.0
    messages: list[str] = field(default_factory=list)  # problems, each with what to do
    can_generate: bool = False
    bake_source: str = ""  # a rig whose motion "Bake to selected rig" would copy ("" = none)
    can_export_bvh: bool = False


def active_armature(context):
    """The active armature, or the armature that deforms the active mesh (e.g. the mannequin)."""
    obj = context.active_object
    if obj is None:
        return None
    if obj.type == "ARMATURE":
        return obj
    if obj.parent is not None and obj.parent.type == "ARMATURE":
        return obj.parent
    for mod in getattr(obj, "modifiers", ()):
        if mod.type == "ARMATURE" and mod.object is not None:
            return mod.object
    return None


def model_state(context) -> ModelState:
    settings = context.scene.kinetic_gan
    try:
        g = runtime.generator_for(settings, context)
    except runtime.ModelError as exc:
        return ModelState(False, str(exc))
    cfg = g.config
    if not runtime.has_metres(g):
        return ModelState(False, runtime.no_metres_message(g), list(cfg.class_names), cfg.fps)
    label = "Bundled model" if settings.model_source == "DEFAULT" else cfg.dataset or "Checkpoint"
    note = runtime.placement_note(g)
    return ModelState(
        True,
        f"{label}: {cfg.n_classes} classes, {cfg.fps:g} fps" + (f"; {note}" if note else ""),
        list(cfg.class_names),
        float(cfg.fps),
        int(cfg.t_size),
    )


def bake_source(context, target=None) -> object | None:
    """A rig other than ``target`` whose active action holds a generated motion.

    Selected rigs come first, then reference rigs of the scene.
    """
    target = target if target is not None else active_armature(context)
    candidates = [o for o in context.selected_objects if o.type == "ARMATURE"]
    candidates += [o for o in context.scene.objects if is_reference_rig(o)]
    for obj in candidates:
        if obj == target:
            continue
        if bridge.has_motion(actions.active_action(obj)):
            return obj
    return None


def has_generated_motion(obj) -> bool:
    return obj is not None and bridge.has_motion(actions.active_action(obj))


def panel_state(context) -> PanelState:
    model = model_state(context)
    obj = active_armature(context)
    if obj is None:
        messages = ["Select an armature, or add the reference rig"]
        if not model.ok:
            messages.insert(0, model.message)
        return PanelState(model=model, target=NO_ARMATURE, messages=messages)
    choice = mapping.resolve(context, obj)
    messages = [] if model.ok else [model.message]
    messages += choice.problems
    settings = context.scene.kinetic_gan
    if model.ok and settings.action_class and settings.action_class not in model.class_names:
        messages.append(
            f"The model has no action class {settings.action_class!r}: pick one from the list"
        )
    source = bake_source(context, obj)
    return PanelState(
        model=model,
        target=MAPPED if choice.ok else NO_MAPPING,
        armature_name=obj.name,
        is_reference=is_reference_rig(obj),
        mapping_label=choice.label,
        confidence=choice.confidence,
        messages=messages,
        can_generate=model.ok and choice.ok and bool(settings.action_class) and not messages,
        bake_source=source.name if source is not None and choice.ok else "",
        can_export_bvh=has_generated_motion(obj) or actions.active_action(obj) is not None,
    )
