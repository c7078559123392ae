"""Run the batch renderer inside a Blender install:

    blender -b -P path/to/kinetic_gan_addon/batch/blender_entry.py -- SPEC.toml --out DIR
    blender -b -P path/to/kinetic_gan_addon/batch/blender_entry.py -- bench

Blender runs this file as a plain script, so it first finds the package it belongs to, without
touching ``sys.path``:

1. if the add-on is installed and enabled as an extension, it is already imported (as
   ``bl_ext.<repository>.kinetic_gan``): the module in ``sys.modules`` whose folder is the
   folder above this file is used;
2. otherwise that folder is imported from its location with ``importlib`` under its own folder
   name (``kinetic_gan_addon`` in a source checkout), which works from a checkout, from an
   unpacked extension zip and from the installed extension's folder.

Arguments after ``--`` are those of ``python -m kinetic_gan_addon.batch``; ``render`` may be
left out (``-- SPEC.toml --out DIR``).
"""

import importlib
import importlib.util
import sys
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parents[1]


def find_package():
    for name, module in list(sys.modules.items()):
        file = getattr(module, "__file__", None)
        if file and Path(file).resolve() == PACKAGE_DIR / "__init__.py":
            return name
    name = PACKAGE_DIR.name
    spec = importlib.util.spec_from_file_location(
        name, PACKAGE_DIR / "__init__.py", submodule_search_locations=[str(PACKAGE_DIR)]
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return name


def blender_args(argv: list[str]) -> list[str]:
    args = argv[argv.index("--") + 1 :] if "--" in argv else []
    if args and args[0] not in ("render", "bench", "-h", "--help"):
        args = ["render", *args]
    return args


def main() -> int:
    package = find_package()
    cli = importlib.import_module(f"{package}.batch.cli")
    return cli.main(blender_args(sys.argv))


if __name__ == "__main__":
    sys.exit(main())
