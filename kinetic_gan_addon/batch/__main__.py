"""``python -m kinetic_gan_addon.batch render SPEC.toml --out DIR`` / ``… bench``."""

import sys

from .cli import main

sys.exit(main())
