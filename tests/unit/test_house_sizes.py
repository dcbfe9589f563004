"""The house rule on sizes, checked on the source (ast): no module of ``rig_sim/`` or ``analysis/`` over 500 lines,
no function over 80 lines (docstring included) unless its docstring says why with the words "over 80 lines".

Rooms that break the rule today are listed in ``KNOWN`` with the room's owner; the list only shrinks: a new
offender fails, and so does a listed one that no longer offends (take it off the list).
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("rig_sim", "analysis")
MAX_MODULE_LINES = 500
MAX_FUNCTION_LINES = 80
EXEMPT = "over 80 lines"

#: (path, function qualname or "" for the module) -> the room's owner, to be split
KNOWN: dict[tuple[str, str], str] = {}


def offenders(source: str, path: str) -> dict[tuple[str, str], int]:
    """(path, qualname or "") -> lines, of the module if it is over the limit and of every function over it whose
    docstring does not say why."""
    out: dict[tuple[str, str], int] = {}
    n = len(source.splitlines())
    if n > MAX_MODULE_LINES:
        out[(path, "")] = n

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                name = prefix + child.name
                if not isinstance(child, ast.ClassDef):
                    lines = child.end_lineno - child.lineno + 1
                    doc = ast.get_docstring(child) or ""
                    if lines > MAX_FUNCTION_LINES and EXEMPT not in doc.lower():
                        out[(path, name)] = lines
                visit(child, name + ".")

    visit(ast.parse(source), "")
    return out


def house_offenders() -> dict[tuple[str, str], int]:
    """:func:`offenders` of every module of the packages."""
    out: dict[tuple[str, str], int] = {}
    for pkg in PACKAGES:
        for p in sorted((ROOT / pkg).rglob("*.py")):
            out.update(offenders(p.read_text(encoding="utf-8"), p.relative_to(ROOT).as_posix()))
    return out


def test_no_new_module_or_function_over_the_limits() -> None:
    new = {k: v for k, v in house_offenders().items() if k not in KNOWN}
    assert not new, "over the size limits (module 500 lines, function 80; split, or say why in the docstring " \
                    f"with '{EXEMPT}'): " + ", ".join(f"{p}:{f or '<module>'} {n} lines" for (p, f), n in new.items())


def test_the_list_of_known_offenders_only_shrinks() -> None:
    now = house_offenders()
    fixed = [k for k in KNOWN if k not in now]
    assert not fixed, f"no longer over the limits, take them off KNOWN: {fixed}"


def test_the_checker_sees_long_functions_and_modules_and_the_stated_reason() -> None:
    body = "\n".join(f"    x{i} = {i}" for i in range(80))
    long_fn = f"def f():\n{body}\n"  # 81 lines
    why = f'def g():\n    """Over 80 lines: one compiled loop."""\n{body}\n'
    short = "def h():\n    return 1\n"
    method = f"class C:\n    def m(self):\n{chr(10).join('    ' + line for line in body.splitlines())}\n"
    src = long_fn + why + short + method + "\n" * 400
    found = offenders(src, "x.py")
    assert found == {("x.py", ""): len(src.splitlines()), ("x.py", "f"): 81, ("x.py", "C.m"): 81}
    assert offenders(short, "y.py") == {}
