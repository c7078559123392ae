"""No import cycles among the project's modules (read from the source, not imported).

A cycle hidden in a function-level import still ties two layers together: the lower module cannot
be read, tested or shipped without the upper one. Shared pieces move down a level instead
(``model_runtime.torch_backend.pth``, ``rigs.table``).
"""

import textwrap

from import_support import cycles, import_graph


def test_no_import_cycles():
    assert cycles(import_graph()) == []


def _tree(tmp_path, files):
    for name, text in files.items():
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text))
    return import_graph(("pkg",), tmp_path)


def test_cycles_through_relative_and_function_level_imports_are_found(tmp_path):
    graph = _tree(
        tmp_path,
        {
            "pkg/__init__.py": "",
            "pkg/low.py": "def f():\n    from .high import g\n",
            "pkg/high.py": "from . import low\n",
            "pkg/sub/__init__.py": "",
            "pkg/sub/a.py": "from ..b import x\n",
            "pkg/b.py": "import pkg.sub.a\n",
            "pkg/typed.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import pkg.low\n",
            "pkg/ok.py": "from .low import f\n",
        },
    )
    assert graph["pkg.low"] == {"pkg.high"} and graph["pkg.typed"] == set()
    assert cycles(graph) == [["pkg.b", "pkg.sub.a"], ["pkg.high", "pkg.low"]]


def test_a_package_front_is_its_init(tmp_path):
    graph = _tree(
        tmp_path,
        {
            "pkg/__init__.py": "from .api import load\n",
            "pkg/api.py": "def load():\n    pass\n",
            "pkg/cli.py": "from . import load\n",
        },
    )
    assert graph == {"pkg": {"pkg.api"}, "pkg.api": set(), "pkg.cli": {"pkg"}}
    assert cycles(graph) == []
