"""Shared test fixtures.

``shared_dir`` is the read-only ``../shared`` folder beside the checkout (CI lays it there too).
``bpy_factory`` gives a Blender session reset to the factory start-up file; tests that register
classes or handlers must unregister them before the test ends (bpy 4.5 hangs at interpreter exit
while anything is still registered). ``model_path``, ``addon`` and ``rigify`` are the add-on
tests' fixtures (their helpers are in addon_support.py); a module may define its own ``addon``.

Test modules never import each other: what they share lives here or in a ``*_support.py`` module
(tests/test_import_boundaries.py checks it).
"""

import os
import sys
from pathlib import Path

import pytest
from addon_support import isolate_rigify, tiny_model

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
_EXIT_STATUS = pytest.StashKey[int]()


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    if not SHARED.is_dir():
        pytest.skip(f"{SHARED} is not present")
    return SHARED


@pytest.fixture(scope="session")
def fixture_dir(shared_dir) -> Path:
    return shared_dir / "fixtures" / "kinetic_gan_reference"


@pytest.fixture
def bpy_factory():
    bpy = pytest.importorskip("bpy")
    bpy.ops.wm.read_factory_settings(use_empty=True)
    yield bpy
    bpy.ops.wm.read_factory_settings(use_empty=True)


@pytest.fixture(scope="session")
def model_path(tmp_path_factory):
    return tiny_model(tmp_path_factory.mktemp("models") / "tiny.safetensors")


@pytest.fixture
def addon(bpy_factory, model_path):
    """The add-on enabled by name (so its preferences exist), numpy backend, the tiny model."""
    import addon_utils

    from kinetic_gan_addon import runtime

    addon_utils.enable("kinetic_gan_addon", default_set=True, handle_error=None)
    try:
        prefs = bpy_factory.context.preferences.addons["kinetic_gan_addon"].preferences
        prefs.backend = "numpy"
        s = bpy_factory.context.scene.kinetic_gan
        s.model_source = "FILE"
        s.model_path = str(model_path)
        s.action_class = "walk"
        s.seed = 42
        s.frames = 32
        yield bpy_factory
    finally:
        runtime.clear_cache()
        addon_utils.disable("kinetic_gan_addon", default_set=True)


@pytest.fixture
def rigify(bpy_factory):
    if isolate_rigify():
        pytest.skip("runs in a fresh process: see test_rigify_tests_in_a_fresh_process")
    import addon_utils

    addon_utils.enable("rigify", default_set=True)
    try:
        yield
    finally:
        addon_utils.disable("rigify", default_set=True)


def pytest_sessionfinish(session, exitstatus):
    session.config.stash[_EXIT_STATUS] = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    """End a bpy 4.x test process without running interpreter finalisation.

    bpy 4.5 deadlocks at interpreter exit once Rigify and torch have both been imported in the
    process (its delayed-close thread waits on a condition variable that finalisation destroys).
    Everything pytest reports is printed by now, so the process ends here with pytest's own exit
    status. bpy 5.x exits normally and is left alone.
    """
    bpy = sys.modules.get("bpy")
    if bpy is None or bpy.app.version >= (5, 0, 0):
        return
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(config.stash.get(_EXIT_STATUS, 0))
