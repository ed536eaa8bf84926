"""The house rules the linters do not hold: the size of a function and of the cosim package.

A function of cosim/, controller/, tools/ or benchmarks/ has at most 100 lines (from its
``def`` to its last line, the docstring included) and at most 12 parameters (every
declared one: ``self``, ``*args`` and ``**kwargs`` count). At most 8 modules sit directly
in cosim/ besides its ``__init__.py``; the rest belongs in its packages.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CHECKED = ("cosim", "controller", "tools", "benchmarks")
MAX_LINES = 100
MAX_PARAMETERS = 12
MAX_TOP_MODULES = 8


def _functions(source: str) -> list[tuple[str, int, int, int]]:
    """``(qualified name, first line, lines, parameters)`` of every function in ``source``."""
    found = []

    def walk(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                args = child.args
                parameters = len(args.posonlyargs) + len(args.args) + len(args.kwonlyargs)
                parameters += (args.vararg is not None) + (args.kwarg is not None)
                lines = (child.end_lineno or child.lineno) - child.lineno + 1
                found.append((prefix + child.name, child.lineno, lines, parameters))
                walk(child, f"{prefix}{child.name}.")
            elif isinstance(child, ast.ClassDef):
                walk(child, f"{prefix}{child.name}.")
            else:
                walk(child, prefix)

    walk(ast.parse(source), "")
    return found


def _violations(root: Path, folders: tuple[str, ...] = CHECKED) -> list[str]:
    out = []
    for folder in folders:
        for path in sorted((root / folder).rglob("*.py")):
            for name, line, lines, parameters in _functions(path.read_text(encoding="utf-8")):
                where = f"{path.relative_to(root)}:{line} {name}"
                if lines > MAX_LINES:
                    out.append(f"{where}: {lines} lines (at most {MAX_LINES})")
                if parameters > MAX_PARAMETERS:
                    out.append(f"{where}: {parameters} parameters (at most {MAX_PARAMETERS})")
    return out


def _top_modules(package: Path) -> list[str]:
    return sorted(p.name for p in package.glob("*.py") if p.name != "__init__.py")


def test_no_function_is_over_100_lines_or_12_parameters():
    violations = _violations(ROOT)
    assert not violations, "split these into named steps:\n" + "\n".join(violations)


def test_at_most_8_modules_sit_directly_in_cosim():
    modules = _top_modules(ROOT / "cosim")
    assert len(modules) <= MAX_TOP_MODULES, (
        f"{len(modules)} modules directly in cosim/ (at most {MAX_TOP_MODULES}; move one into its package): "
        + ", ".join(modules)
    )


def test_the_walk_names_a_long_function_and_a_long_signature(tmp_path):
    """The checks can fail: a function of 101 lines (def, a docstring line, 99 statements)
    and one of 13 parameters are named; one of exactly 100 lines and 12 parameters is not."""
    body = "".join(f"    x{i} = {i}\n" for i in range(99))
    (tmp_path / "tools").mkdir()
    (tmp_path / "tools" / "long.py").write_text(
        f'def too_long():\n    """Doc."""\n{body}\n\n'
        f"def just_fits():\n{body}\n\n"
        "class C:\n    def wide(self, a, b, c, d, e, f, g, h, i, j, k, *, l):\n        pass\n\n"
        "    def fits(self, a, b, c, d, e, f, g, h, i, *args, **kwargs):\n        pass\n",
        encoding="utf-8",
    )
    assert _violations(tmp_path, ("tools",)) == [
        "tools/long.py:1 too_long: 101 lines (at most 100)",
        "tools/long.py:207 C.wide: 13 parameters (at most 12)",
    ]


def test_the_count_of_cosim_modules_leaves_out_init_and_packages(tmp_path):
    package = tmp_path / "cosim"
    (package / "run").mkdir(parents=True)
    for name in ("__init__.py", "a.py", "b.py", "run/__init__.py", "run/c.py"):
        (package / name).write_text("", encoding="utf-8")
    assert _top_modules(package) == ["a.py", "b.py"]
