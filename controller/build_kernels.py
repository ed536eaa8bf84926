"""Build the project's ahead-of-time kernel modules: ``python -m controller.build_kernels``.

It builds each :class:`~controller.aot.AotModule` named ``package.module:NAME`` on the
command line that is missing or out of date, and prints where each one is (default:
:data:`controller.kernel_layout.CONTROLLER_KERNELS`); ``make kernels`` names the
controller's and the compiled loop's (:data:`cosim.loop.compiled.LOOP_KERNELS`) when
it installs the project, so a first run loads them at once. With
``--compile REPR DIR`` it is the build child of :meth:`controller.aot.AotModule.build`.
"""

from __future__ import annotations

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
    if any(":" not in name for name in argv):
        print(
            "usage: python -m controller.build_kernels [package.module:NAME ...]   "
            "(each NAME an AotModule; default: controller.kernel_layout:CONTROLLER_KERNELS)",
            file=sys.stderr,
        )
        return 2
    for name in argv or ["controller.kernel_layout:CONTROLLER_KERNELS"]:
        module_name, _, attribute = name.partition(":")
        module = getattr(importlib.import_module(module_name), attribute)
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
