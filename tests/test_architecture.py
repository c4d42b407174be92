"""The shape of the source tree that docs/architecture.md promises.

No function in ``src/dynmass`` is longer than 120 lines of code (its numpydoc docstring, with the
equations and the example, not counted): a longer one is a composition waiting to be written as
named stages (issue 15).
"""

from __future__ import annotations

import ast
from pathlib import Path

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


def test_the_example_set_up_is_loaded_only_when_asked_for() -> None:
    """``dm.timedomain`` keeps the names of the example set-up that moved to the examples layer
    (``examples/setups.py``) without importing it; ``dm.examples`` loads it on first use too."""
    import subprocess
    import sys

    code = (
        "import sys, dynmass.timedomain as td, dynmass.examples as ex\n"
        "assert 'dynmass.examples.setups' not in sys.modules\n"
        "from dynmass.examples import setups\n"
        "assert td.example_setup is ex.example_setup is setups.example_setup\n"
        "assert td.example_plant is setups.example_plant and td.example_shaker is setups.example_shaker\n"
        "assert 'example_setup' in dir(td) and 'setups' in dir(ex)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=None, check=False)
    assert done.returncode == 0, done.stderr
