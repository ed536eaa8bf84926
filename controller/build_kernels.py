"""Build the project's ahead-of-time kernel modules: ``python -m controller.build_kernels``.

Without arguments it builds every module that is missing or out of date
(:data:`controller.kernel_layout.CONTROLLER_KERNELS` and, with cosim installed,
:data:`cosim.compiled_loop.LOOP_KERNELS`) and prints where each one is; ``make``
runs it when it installs the project, so a first run loads them at once. With
``--compile REPR DIR`` it is the build child of :meth:`controller.aot.AotModule.build`.
"""

from __future__ import annotations

import contextlib
import importlib
import sys
from collections.abc import Sequence

from controller.aot import AotBuildError, AotModule, parse_kernel_type


def _numba_type(spec: str):
    """The numba type of one spec (build time only: imports numba)."""
    from numba import types

    text = spec.strip()
    if text == "none":
        return types.none
    if text.startswith("("):
        return types.Tuple(tuple(_numba_type(part) for part in text.strip("()").split(",")))
    kind = parse_kernel_type(text)
    scalar = {"float64": types.float64, "int64": types.int64, "bool": types.boolean}[kind.dtype]
    if kind.ndim == 0:
        return scalar
    return types.Array(scalar, kind.ndim, "C", readonly=kind.readonly)


def _compile(module: AotModule, output_dir: str) -> None:
    """The build child: compile ``module``'s exports with numba.pycc into ``output_dir``."""
    from numba.pycc import CC

    source = importlib.import_module(module.table)
    cc = CC(module.name)
    cc.output_dir = output_dir
    cc.verbose = True
    for name, (result, arguments) in module.exports.items():
        signature = _numba_type(result)(*(_numba_type(a) for a in arguments))
        cc.export(name, signature)(getattr(source, name).py_func)
    cc.compile()


def main(argv: Sequence[str]) -> int:
    if len(argv) == 3 and argv[0] == "--compile":
        _compile(_module_from_repr(argv[1]), argv[2])
        return 0
    if argv:
        print(
            "usage: python -m controller.build_kernels   (builds every kernel module of the project)", file=sys.stderr
        )
        return 2
    from controller.kernel_layout import CONTROLLER_KERNELS

    modules = [CONTROLLER_KERNELS]
    with contextlib.suppress(ImportError):  # the master's loop, when cosim is installed alongside
        from cosim.compiled_loop import LOOP_KERNELS

        modules.append(LOOP_KERNELS)
    for module in modules:
        try:
            print(f"{module.name}: {module.build()}")
        except AotBuildError as exc:
            print(f"controller.build_kernels: {exc}", file=sys.stderr)
            return 1
    return 0


def _module_from_repr(text: str) -> AotModule:
    """The AotModule a build child is given (its ``repr``: plain strings and tuples)."""
    import ast

    call = ast.parse(text, mode="eval").body
    if not (isinstance(call, ast.Call) and isinstance(call.func, ast.Name) and call.func.id == "AotModule"):
        raise ValueError(f"not an AotModule: {text[:80]!r}")
    fields = {str(keyword.arg): ast.literal_eval(keyword.value) for keyword in call.keywords}
    return AotModule(**fields)


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
