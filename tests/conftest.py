"""Shared test fixtures.

``shared_dir`` is the read-only ``../shared`` folder beside the checkout (CI lays it there too).
``bpy_factory`` gives a Blender session reset to the factory start-up file; tests that register
classes or handlers must unregister them before the test ends (bpy 4.5 hangs at interpreter exit
while anything is still registered).
"""

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"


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
