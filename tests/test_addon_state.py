"""Registration, preferences, and the logic behind the panel (every state it shows)."""

import pytest
from addon_support import metarig, reference

pytestmark = pytest.mark.bpy


def test_register_unregister_twice(bpy_factory):
    import kinetic_gan_addon

    bpy = bpy_factory
    for _ in range(2):
        kinetic_gan_addon.register()
        try:
            assert hasattr(bpy.types.Scene, "kinetic_gan")
            from model_runtime.request import DEFAULT_PSI

            assert bpy.context.scene.kinetic_gan.psi == pytest.approx(DEFAULT_PSI)
            assert hasattr(bpy.types, "KINETIC_GAN_OT_generate_action")
            assert hasattr(bpy.types, "VIEW3D_PT_kinetic_gan")
        finally:
            kinetic_gan_addon.unregister()
        assert not hasattr(bpy.types.Scene, "kinetic_gan")
        assert not hasattr(bpy.types, "KINETIC_GAN_OT_generate_action")
        assert not hasattr(bpy.types, "VIEW3D_PT_kinetic_gan")


def test_preferences_are_keyed_on_the_package(addon, tmp_path):
    from kinetic_gan_addon import preferences

    assert preferences.KINETIC_GAN_AddonPreferences.bl_idname == "kinetic_gan_addon"
    stored = addon.context.preferences.addons["kinetic_gan_addon"].preferences
    stored.models_folder = str(tmp_path)
    prefs = preferences.get_preferences(addon.context)
    assert (prefs.backend, prefs.device, prefs.models_folder) == ("numpy", "cpu", str(tmp_path))


def test_preferences_default_when_registered_directly(bpy_factory):
    import kinetic_gan_addon
    from kinetic_gan_addon import preferences

    kinetic_gan_addon.register()
    try:
        prefs = preferences.get_preferences(bpy_factory.context)
        assert (prefs.backend, prefs.device, prefs.models_folder) == ("auto", "cpu", "")
    finally:
        kinetic_gan_addon.unregister()


def test_models_folder_lists_checkpoints(addon, tmp_path, model_path):
    import shutil

    from kinetic_gan_addon import state

    bpy = addon
    shutil.copy(model_path, tmp_path / "mine.safetensors")
    (tmp_path / "readme.txt").write_text("not a model")
    bpy.context.preferences.addons["kinetic_gan_addon"].preferences.models_folder = str(tmp_path)
    s = bpy.context.scene.kinetic_gan
    s.model_source = "LIBRARY"
    s.model_library = "mine.safetensors"
    st = state.model_state(bpy.context)
    assert st.ok and st.class_names == ["walk", "run", "wave"]


def test_state_no_armature(addon):
    from kinetic_gan_addon import state

    st = state.panel_state(addon.context)
    assert st.target == state.NO_ARMATURE and not st.can_generate
    assert st.model.ok and st.model.class_names == ["walk", "run", "wave"]
    assert "Select an armature, or add the reference rig" in st.messages


def test_state_valid_mapping_on_reference_rig(addon):
    from kinetic_gan_addon import state

    rig = reference(addon)
    st = state.panel_state(addon.context)
    assert st.target == state.MAPPED and st.is_reference and st.armature_name == rig.name
    assert st.mapping_label == "ntu25" and st.confidence == 1.0
    assert st.can_generate and st.messages == []
    assert not st.can_export_bvh  # no action yet


def test_state_valid_mapping_detected_on_metarig(addon, rigify):
    from kinetic_gan_addon import state

    metarig(addon)
    st = state.panel_state(addon.context)
    assert st.target == state.MAPPED and not st.is_reference
    assert st.mapping_label.endswith("(detected)") and st.confidence >= 0.5
    assert st.can_generate


def test_state_armature_without_mapping(addon):
    from kinetic_gan_addon import scene, state

    bpy = addon
    rig = scene.build_armature(
        bpy.context, "Tail", ["a", "b"], [-1, 0], [[0, 0, 0], [0, 0, 1]], [[0, 0, 1], [0, 0, 2]]
    )
    bpy.context.view_layer.objects.active = rig
    st = state.panel_state(bpy.context)
    assert st.target == state.NO_MAPPING and not st.can_generate
    assert any("choose a preset" in m for m in st.messages)


def test_state_unreadable_model(addon, tmp_path):
    from kinetic_gan_addon import state

    bpy = addon
    reference(bpy)
    bad = tmp_path / "bad.safetensors"
    bad.write_bytes(b"\0" * 16)
    bpy.context.scene.kinetic_gan.model_path = str(bad)
    st = state.panel_state(bpy.context)
    assert not st.model.ok and "Cannot read model 'bad.safetensors'" in st.model.message
    assert st.target == state.MAPPED and not st.can_generate
    assert st.model.message in st.messages


def test_state_unknown_class(addon):
    from kinetic_gan_addon import state

    reference(addon)
    addon.context.scene.kinetic_gan.action_class = "fly"
    st = state.panel_state(addon.context)
    assert not st.can_generate and any("'fly'" in m for m in st.messages)


def test_class_search_lists_the_model_classes(addon):
    from kinetic_gan_addon import properties

    s = addon.context.scene.kinetic_gan
    assert properties._search_classes(s, addon.context, "") == ["walk", "run", "wave"]
    assert properties._search_classes(s, addon.context, "W") == ["walk", "wave"]


def test_new_seed_changes_the_seed(addon):
    s = addon.context.scene.kinetic_gan
    before = s.seed
    assert addon.ops.kinetic_gan.new_seed() == {"FINISHED"}
    assert s.seed != before


def test_state_bundled_model(addon):
    """The bundled model: usable when models/cmu_default.safetensors is installed, otherwise a
    message that says so (the panel shows it and Generate refuses)."""
    from kinetic_gan_addon import state
    from kinetic_gan_addon.deps import model_runtime

    addon.context.scene.kinetic_gan.model_source = "DEFAULT"
    st = state.model_state(addon.context)
    installed = (model_runtime.api.models_dir() / model_runtime.api.DEFAULT_MODEL).is_file()
    assert st.ok == installed
    if installed:
        assert st.message.startswith("Bundled model:") and st.class_names
    else:
        assert "the default model is not installed" in st.message


def test_panels_name_real_properties_operators_and_icons(addon):
    """draw() cannot run without a UI; check what it names exists in this Blender."""
    import inspect
    import re

    from kinetic_gan_addon import panels

    bpy = addon
    src = inspect.getsource(panels)
    icons = bpy.types.UILayout.bl_rna.functions["label"].parameters["icon"].enum_items.keys()
    assert set(re.findall(r'icon="([A-Z_]+)"', src)) <= set(icons)
    settings = bpy.context.scene.kinetic_gan.bl_rna.properties.keys()
    named = set(re.findall(r'prop(?:_search)?\(settings, "(\w+)"', src))
    assert named and named <= set(settings)
    for op in re.findall(r'operator\("kinetic_gan\.(\w+)"', src):
        assert hasattr(bpy.ops.kinetic_gan, op) and getattr(bpy.ops.kinetic_gan, op).idname()
    row = bpy.context.scene.kinetic_gan.mapping.add().bl_rna.properties.keys()
    assert {"role", "bone", "chain"} <= set(row)


def test_device_preference_reaches_the_torch_backend(addon):
    bpy = addon
    stored = bpy.context.preferences.addons["kinetic_gan_addon"].preferences
    before = stored.backend, stored.device
    try:
        _check_device_preference(bpy, stored)
    finally:
        stored.backend, stored.device = before


def _check_device_preference(bpy, stored):
    from kinetic_gan_addon import runtime

    s = bpy.context.scene.kinetic_gan
    stored.backend, stored.device = "numpy", "cuda"
    assert runtime.generator_for(s).backend == "numpy"  # numpy runs on the CPU, device unused
    torch = pytest.importorskip("torch", reason="the torch backend needs torch")

    stored.backend, stored.device = "torch", "cpu"
    g = runtime.generator_for(s)
    assert (g.backend, g.device) == ("torch", "cpu")
    stored.device = "cuda"
    if torch.cuda.is_available():
        assert runtime.generator_for(s).device == "cuda"
    else:
        reference(bpy)
        with pytest.raises(RuntimeError, match="no usable CUDA GPU"):
            bpy.ops.kinetic_gan.generate_action()
