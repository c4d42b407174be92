"""The shape of the source tree that docs/architecture.md promises.

No function in ``src/dynmass`` is longer than 120 lines of code (its numpydoc docstring, with the
equations and the example, not counted): a longer one is a composition waiting to be written as
named stages (issue 15).
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "dynmass"
MAX_LINES = 120


def _docstring_lines(node: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    first = node.body[0]
    if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and isinstance(first.value.value, str):
        return (first.end_lineno or first.lineno) - first.lineno + 1
    return 0


def long_functions(root: Path, limit: int = MAX_LINES) -> list[str]:
    """Every function under ``root`` longer than ``limit`` lines, as ``file:line name (n lines)``."""
    found = []
    for path in sorted(root.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = (node.end_lineno or node.lineno) - node.lineno + 1 - _docstring_lines(node)
                if length > limit:
                    found.append(f"{path.relative_to(root)}:{node.lineno} {node.name} ({length} lines)")
    return found


def test_no_function_in_src_is_longer_than_the_limit() -> None:
    assert long_functions(SRC) == []


def test_the_check_finds_a_long_function(tmp_path: Path) -> None:
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_LINES))
    doc = '    """A docstring.\n\n' + "    More text.\n" * 200 + '    """\n'
    text = f"def too_long():\n{body}\n\n\ndef documented():\n{doc}    pass\n"
    (tmp_path / "long.py").write_text(text, encoding="utf-8")
    assert long_functions(tmp_path) == [f"long.py:1 too_long ({MAX_LINES + 1} lines)"]


def _in_a_fresh_interpreter(code: str) -> None:
    """Run ``code`` in a new Python (nothing of dynmass imported yet); fail with its traceback."""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr


def test_the_example_set_up_is_loaded_only_when_asked_for() -> None:
    """``dm.timedomain`` keeps the names of the example set-up that moved to the examples layer
    (``examples/setups.py``) without importing it; ``dm.examples`` loads it on first use too."""
    _in_a_fresh_interpreter(
        "import sys, dynmass.timedomain as td, dynmass.examples as ex\n"
        "assert 'dynmass.examples.setups' not in sys.modules\n"
        "from dynmass.examples import setups\n"
        "assert td.example_setup is ex.example_setup is setups.example_setup\n"
        "assert td.example_plant is setups.example_plant and td.example_shaker is setups.example_shaker\n"
        "assert 'example_setup' in dir(td) and 'setups' in dir(ex)\n"
    )


def test_the_io_shims_load_the_moved_names_only_when_asked_for() -> None:
    """``dynmass.io.study``, ``io.run`` and ``io.export`` keep the names that moved to ``workflows`` and
    ``examples`` (one release) without importing those layers: the contract has no ignored import."""
    _in_a_fresh_interpreter(
        "import sys, dynmass.io.study, dynmass.io.run, dynmass.io.export\n"
        "assert not [m for m in sys.modules if m.startswith(('dynmass.workflows', 'dynmass.examples'))]\n"
        "from dynmass.io import study, run, export\n"
        "from dynmass.workflows import schema, load, run as wrun\n"
        "from dynmass.examples import export as ex\n"
        "assert study.Study is schema.Study and study.load_study is load.load_study and study.G is schema.G\n"
        "assert run.run_study is wrun.run_study and run.RunResult is wrun.RunResult\n"
        "assert export.export_examples is ex.export_examples and export.SETS is ex.SETS\n"
        "for mod in (study, run, export):\n"
        "    assert all(hasattr(mod, n) for n in mod.__all__), mod\n"
        "    try:\n"
        "        mod.no_such_name\n"
        "    except AttributeError:\n"
        "        pass\n"
        "    else:\n"
        "        raise AssertionError(mod)\n"
    )


@pytest.mark.parametrize("module, name", [("dynmass.timedomain.plant", "example_plant"),
                                          ("dynmass.timedomain.shaker", "example_shaker"),
                                          ("dynmass.timedomain.simulate", "example_setup")])
def test_moved_example_setups_still_import_from_their_old_modules_with_a_warning(module, name):
    import importlib

    from dynmass.examples import setups

    old = importlib.import_module(module)
    with pytest.warns(DeprecationWarning, match=rf"{module}\.{name} moved to dynmass\.examples\.setups"):
        obj = getattr(old, name)
    assert obj is getattr(setups, name)
