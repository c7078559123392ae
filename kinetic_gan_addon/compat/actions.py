"""Blender's action API from 4.2 to 5.3, behind a handful of functions.

Two layouts exist:

- **legacy** (4.2, 4.3): ``Action.fcurves`` / ``Action.groups``; an action is assigned with
  ``AnimData.action`` and there are no slots.
- **layered / slotted** (4.4 and later; the only one from 5.0, where ``Action.fcurves`` is gone):
  ``Action.layers[i].strips[j]`` (a keyframe strip) holds one *channelbag* per action *slot*, and
  the channelbag holds the F-curves and groups. The ID that uses the action picks its slot with
  ``AnimData.action_slot``.

Everything else in the add-on goes through :class:`ActionChannels` and the functions below, so
no other module looks at :data:`LAYERED`. In 4.4/4.5, curves created for an action that is
already assigned can land on a slot other than the one the ID uses; :func:`new_action` therefore
returns the channels first and :func:`assign_action` is called once they are written.
"""

from __future__ import annotations

from dataclasses import dataclass

import bpy

#: True where actions have layers, strips, slots and channelbags (Blender 4.4+).
LAYERED = bpy.app.version >= (4, 4, 0)
#: True where ``Action.fcurves`` exists (up to 4.5; a proxy for the first slot from 4.4).
HAS_LEGACY_FCURVES = bpy.app.version < (5, 0, 0)
# ``ActionChannelbagFCurves.new(..., group_name=)`` (5.0+); before, the group is set afterwards.
_FCURVES_NEW_HAS_GROUP = (
    LAYERED
    and "group_name" in bpy.types.ActionChannelbagFCurves.bl_rna.functions["new"].parameters.keys()
)


@dataclass
class ActionChannels:
    """Where the F-curves of one action for one ID live.

    :param action: the action.
    :param slot: the action slot (4.4+), ``None`` with the legacy layout.
    :param container: the object holding ``fcurves`` and ``groups`` (a channelbag, or the
        action itself with the legacy layout).
    """

    action: bpy.types.Action
    slot: object | None
    container: object

    @property
    def fcurves(self):
        return self.container.fcurves

    @property
    def groups(self):
        return self.container.groups

    def new_fcurve(self, data_path: str, index: int = 0, group: str = ""):
        """Create an F-curve, in group ``group`` when it is not empty (created on demand)."""
        if not LAYERED:
            if group:
                return self.container.fcurves.new(data_path, index=index, action_group=group)
            return self.container.fcurves.new(data_path, index=index)
        if group and _FCURVES_NEW_HAS_GROUP:
            return self.container.fcurves.new(data_path, index=index, group_name=group)
        fcurve = self.container.fcurves.new(data_path, index=index)
        if group:
            grp = self.container.groups.get(group) or self.container.groups.new(group)
            fcurve.group = grp
        return fcurve


def new_action(name: str, id_type: str = "OBJECT", slot_name: str = "") -> ActionChannels:
    """Create an empty action with one layer, one keyframe strip and one slot for ``id_type``.

    :param name: the action's name (Blender adds ``.001`` … when it is taken).
    :param id_type: the ID type the action animates (``'OBJECT'`` for an armature object).
    :param slot_name: the slot's name, usually the animated ID's name.
    """
    action = bpy.data.actions.new(name)
    if not LAYERED:
        action.id_root = id_type
        return ActionChannels(action=action, slot=None, container=action)
    slot = action.slots.new(id_type=id_type, name=slot_name or name)
    layer = action.layers.new("Layer")
    strip = layer.strips.new(type="KEYFRAME")
    return ActionChannels(action=action, slot=slot, container=strip.channelbag(slot, ensure=True))


def channels_for(id_data: bpy.types.ID, action: bpy.types.Action | None = None):
    """The :class:`ActionChannels` ``id_data`` reads from ``action`` (default: its active one).

    Returns ``None`` when there is no such action or (4.4+) no channelbag for the slot.
    """
    anim = id_data.animation_data
    if action is None:
        action = anim.action if anim else None
    if action is None:
        return None
    if not LAYERED:
        return ActionChannels(action=action, slot=None, container=action)
    slot = anim.action_slot if anim and anim.action == action else None
    if slot is None and len(action.slots) == 1:
        slot = action.slots[0]
    if slot is None:
        return None
    for layer in action.layers:
        for strip in layer.strips:
            if strip.type == "KEYFRAME":
                bag = strip.channelbag(slot)
                if bag is not None:
                    return ActionChannels(action=action, slot=slot, container=bag)
    return None


def action_fcurves(id_data: bpy.types.ID, action: bpy.types.Action | None = None) -> list:
    """The F-curves that animate ``id_data`` from ``action`` (default: its active action)."""
    channels = channels_for(id_data, action)
    return [] if channels is None else list(channels.fcurves)


def assign_action(id_data: bpy.types.ID, channels: ActionChannels) -> None:
    """Make ``channels.action`` the active action of ``id_data``, on the channels' slot."""
    anim = id_data.animation_data or id_data.animation_data_create()
    anim.action = channels.action
    if LAYERED and anim.action_slot != channels.slot:
        anim.action_slot = channels.slot


def active_action(id_data: bpy.types.ID) -> bpy.types.Action | None:
    anim = id_data.animation_data
    return anim.action if anim else None


def push_to_nla(
    id_data: bpy.types.ID, channels: ActionChannels, start: float, track_name: str = ""
) -> bpy.types.NlaStrip:
    """Put the action on a new NLA track of ``id_data`` as one strip starting at ``start``."""
    anim = id_data.animation_data or id_data.animation_data_create()
    track = anim.nla_tracks.new()
    track.name = track_name or channels.action.name
    strip = track.strips.new(channels.action.name, int(start), channels.action)
    if LAYERED and channels.slot is not None and strip.action_slot != channels.slot:
        strip.action_slot = channels.slot
    return strip
