"""Shared test fixtures.

``shared_dir`` is the read-only ``../shared`` folder beside the checkout (CI lays it there too).
``bpy_factory`` gives a Blender session reset to the factory start-up file; tests that register
classes or handlers must unregister them before the test ends (bpy 4.5 hangs at interpreter exit
while anything is still registered).
"""

import os
import sys
from pathlib import Path

import pytest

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
