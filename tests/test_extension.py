"""The built extension zip validates, installs, enables, disables and re-enables in real Blender."""

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from tools import build_extension

pytest.importorskip("bpy")
SCRIPT = Path(__file__).with_name("blender_scripts") / "install_extension.py"


@pytest.fixture(scope="module")
def built_zip(tmp_path_factory):
    out = tmp_path_factory.mktemp("dist")
    return build_extension.build(out, stage_dir=out / "stage" / "kinetic_gan")


def test_zip_layout(built_zip):
    assert built_zip.name.startswith("kinetic_gan-") and built_zip.suffix == ".zip"
    names = set(zipfile.ZipFile(built_zip).namelist())
    assert {"blender_manifest.toml", "__init__.py", "deps.py"} <= names
    assert "model_runtime/__init__.py" in names and "rigs/__init__.py" in names
    # Training code and tests stay out of the extension; no pickled or cached files.
    assert not any(n.startswith(("model_runtime/train", "tests/")) for n in names)
    assert not any(n.endswith(".pyc") for n in names)
    # Exactly the declared files (test_extension_contents checks the declaration itself).
    declared = {rel for _, rel in build_extension.shipped_files()}
    assert names == declared | build_extension.extras()


def test_manifest_error_fails_build(tmp_path, monkeypatch):
    bad = tmp_path / "repo"
    bad.mkdir()
    text = (build_extension.REPO / "blender_manifest.toml").read_text()
    (bad / "blender_manifest.toml").write_text(text.replace('type = "add-on"', 'type = "nope"'))
    cli = build_extension.find_blender_ext_cli()
    with pytest.raises(SystemExit, match="validate failed"):
        build_extension.run_cli(cli, "validate", str(bad))


@pytest.mark.bpy
def test_install_enable_disable_reenable(built_zip, tmp_path):
    user = tmp_path / "user"
    user.mkdir()
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(user))
    proc = subprocess.run(
        [sys.executable, str(SCRIPT), str(built_zip), str(tmp_path / "repo")],
        capture_output=True,
        text=True,
        timeout=180,
        env=env,
    )
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
    assert proc.returncode == 0 and lines, proc.stdout[-3000:] + proc.stderr[-3000:]
    res = json.loads(lines[-1][len("RESULT ") :])
    assert Path(res["repo"]["directory"]) == tmp_path / "repo"
    assert res["module_file"].startswith(str(tmp_path / "repo"))
    for state in ("installed", "reenabled"):
        assert res[state]["enabled"] and res[state]["operator"] and res[state]["scene_settings"]
        assert res[state]["panels"], res[state]
    for state in ("disabled", "final"):
        assert not res[state]["enabled"] and not res[state]["operator"]
        assert not res[state]["scene_settings"] and res[state]["panels"] == []
