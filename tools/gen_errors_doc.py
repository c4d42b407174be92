"""Regenerate ``docs/errors.md`` from the bad-input table of ``tests/test_bad_input.py``.

The table (entry point, bad input, the call, the expected error) lives in the test
module, so the page and the tests cannot drift: this script makes every bad call,
records what the user really gets (exception class and message) and writes one table
per entry point.  ``tests/test_bad_input.py::test_errors_doc_is_up_to_date`` fails
when the committed page differs from what this script writes.

Usage::

    python tools/gen_errors_doc.py           # write docs/errors.md
    python tools/gen_errors_doc.py --check   # exit 1 if docs/errors.md is stale
"""

from __future__ import annotations

import argparse
import importlib.util
import re
import sys
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[1]
TABLE = ROOT / "tests" / "test_bad_input.py"
DOC = ROOT / "docs" / "errors.md"
#: longest message shown in a table cell (the full message is what the test checks)
MAX_MESSAGE = 220

HEADER = """\
# Errors: what you get for bad input

Every public entry point of dynmass checks its arguments and raises an error that
**names the argument**, says what was expected and what was given -- never a silent
NaN, never a bare numpy traceback from deep inside.  The tables below list, per entry
point, the bad inputs it was tried with and what the user gets (the exception class and
its message, shortened).  Each row is a test in `tests/test_bad_input.py`, which also
checks that the error was raised by dynmass code itself (the last frame of the
traceback is in the dynmass package).

This page is generated: `python tools/gen_errors_doc.py` rewrites it from the table in
the test module, and a test fails when it is out of date.

## The exception classes

All of them derive from `dynmass.errors.DynmassError` *and* from the built-in exception
a Python user expects, so `except ValueError` keeps working:

| class | also a | raised for |
| --- | --- | --- |
{classes}

Rows marked **known gap** are entry points that do not yet meet the rule (their module
is still being worked on); the test expects them to fail (`xfail(strict=True)`), so it
flags the fix when it lands.  Paths of scratch files are shown as `<tmp>`, and the
memory limit of this machine (half its physical memory) as `<limit>`, the folder of the
installed packages as `<site-packages>`, and a number at
round-off level (written with an exponent of -10 or below), which depends on the BLAS
kernels and thread count of the machine, as `<round-off>`.
"""


def load_table(path: Path = TABLE) -> ModuleType:
    """Import the test module that holds ``ROWS`` (without pytest)."""
    name = "_dynmass_bad_input_table"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:  # pragma: no cover
        raise SystemExit(f"cannot load {path}")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod  # dataclasses look their module up here
    spec.loader.exec_module(mod)
    return mod


def _cell(text: str) -> str:
    """Markdown-table-safe single line (``[...]`` escaped: ``a[0] and a[1]`` is not a reference link)."""
    text = " ".join(text.split())
    return text.replace("\\", "\\\\").replace("|", "\\|").replace("[", "\\[")


def _shorten(text: str, n: int = MAX_MESSAGE) -> str:
    return text if len(text) <= n else text[: n - 3].rstrip() + "..."


def _mask(text: str, table: ModuleType) -> str:
    """Remove what depends on the machine or the run: scratch paths, the memory limit, install paths, round-off."""
    text = text.replace(str(table.tmpdir()), "<tmp>")
    text = re.sub(r"the [\d.,]+ GiB one operation may use", "the <limit> GiB one operation may use", text)
    # where the packages are installed (pyyeti's shipped data files) depends on the environment
    text = re.sub(r"/[^\s'\"]*/site-packages/", "<site-packages>/", text)
    # a number at round-off level depends on the BLAS kernels and thread count of the machine
    text = re.sub(r"(?<![\w.])\d+(?:\.\d+)?e-(?:1\d|[2-9]\d|\d{3,})\b", "<round-off>", text)
    return text


def _what(err: BaseException | None, table: ModuleType) -> str:
    if err is None:
        return "no error"
    cls = type(err)
    name = cls.__name__
    msg = _mask(str(err), table)
    if not isinstance(err, table.DynmassError):
        origin = cls.__module__.split(".")[0]
        name += " (not a dynmass error)" if origin == "builtins" else f" from {origin} (not a dynmass error)"
    return f"`{name}`: {_cell(_shorten(msg))}"


def _class_row(cls: type, name: str) -> str:
    bases = [b.__name__ for b in cls.__mro__[1:] if b.__module__ == "builtins" and b not in (Exception, BaseException, object)]
    doc = (cls.__doc__ or "").strip().split("\n\n")[0]
    return f"| `{name}` | {', '.join(f'`{b}`' for b in bases)} | {_cell(doc)} |"


def _classes(table: ModuleType) -> str:
    import dynmass.errors as errs

    rows = [_class_row(getattr(errs, n), n) for n in errs.__all__ if getattr(errs, n) is not errs.DynmassError]
    extra = [r.exc for r in table.ROWS if r.exc.__module__ != "dynmass.errors"]
    for cls in dict.fromkeys(extra):
        rows.append(_class_row(cls, f"{cls.__module__.removeprefix('dynmass.')}.{cls.__name__}"))
    return "\n".join(rows)


def render(table: ModuleType | None = None) -> str:
    """The text of ``docs/errors.md`` (every bad call is made once)."""
    table = load_table() if table is None else table
    groups: dict[str, list[str]] = {}
    for row in table.ROWS:
        what = _what(table.outcome(row), table)
        if row.xfail:
            what = f"**known gap** -- {_cell(row.xfail)}; today: {what}"
        groups.setdefault(row.entry, []).append(f"| {_cell(row.bad)} | {what} |")
    parts = [HEADER.format(classes=_classes(table))]
    for entry, lines in groups.items():
        parts.append(f"## `{entry}`\n\n| bad input | what you get |\n| --- | --- |\n" + "\n".join(lines) + "\n")
    n_gaps = sum(1 for r in table.ROWS if r.xfail)
    parts.append(
        f"---\n\n{len(table.ROWS)} bad calls over {len(groups)} entry points; {n_gaps} known gap(s).\n"
    )
    return "\n".join(parts)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if docs/errors.md differs from the generated text")
    args = ap.parse_args(argv)
    text = render()
    if args.check:
        current = DOC.read_text(encoding="utf-8") if DOC.exists() else ""
        if current != text:
            print(f"{DOC.relative_to(ROOT)} is stale: run python tools/gen_errors_doc.py", file=sys.stderr)
            return 1
        print(f"{DOC.relative_to(ROOT)} is up to date")
        return 0
    DOC.write_text(text, encoding="utf-8")
    print(f"wrote {DOC.relative_to(ROOT)} ({len(text.splitlines())} lines)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
