"""controller.aot: the kernels compiled ahead of time, their argument checks and the JIT fallback.

That the compiled rows equal the Python loop's is tested in tests/loop/test_compiled_loop.py (the
default backend is the ahead-of-time one), and that a run imports no numba in
tests/test_lazy_imports.py.
"""

import warnings

import numpy as np
import pytest

from controller import kernels
from controller.aot import AotModule
from controller.kernel_layout import CONTROLLER_KERNELS, PAR_SIZE, STATE_SIZE
from cosim.fmi.kernel_layout import DOPRI5_KERNELS


def test_the_controller_kernels_are_the_extension_and_agree_with_the_jit_bit_for_bit():
    compiled = CONTROLLER_KERNELS.load()
    assert compiled.__name__ == CONTROLLER_KERNELS.name and compiled is not kernels
    assert CONTROLLER_KERNELS.path().is_file()
    rng = np.random.default_rng(5)
    for kind in range(4):
        for y in rng.normal(scale=3.0, size=20):
            assert compiled.smooth_sign(y, kind, 2.5, 0.1) == kernels.smooth_sign(y, kind, 2.5, 0.1)
    assert compiled.memory_decay_gain(0.7, 1e-3) == kernels.memory_decay_gain(0.7, 1e-3)
    # a controller step on arbitrary (finite) parameters and states: every output bit equal
    par = rng.uniform(0.1, 1.0, PAR_SIZE)
    par[56] = 1.3  # Phi
    par[70] = 0.0  # smooth sign
    par[79] = np.inf  # no saturation
    par.flags.writeable = False
    state_a, state_b = rng.uniform(-1, 1, STATE_SIZE), None
    state_b = state_a.copy()
    sig_a, sig_b = np.zeros(12), np.zeros(12)
    for e in rng.normal(size=(50, 4)):
        u_a = compiled.proposed_step(par, state_a, e, sig_a)
        u_b = kernels.proposed_step(par, state_b, e, sig_b)
        assert u_a == u_b
        np.testing.assert_array_equal(state_a, state_b)
        np.testing.assert_array_equal(sig_a, sig_b)


def test_argument_checks_name_the_argument_and_the_problem():
    check = CONTROLLER_KERNELS.check_arguments
    par = np.zeros(PAR_SIZE)
    par.flags.writeable = False
    good = [par, np.zeros(STATE_SIZE), np.zeros(4), np.zeros(12)]
    check("proposed_step", good)  # a read-only array where the kernel only reads
    with pytest.raises(
        TypeError, match=r"proposed_step: argument 2 \(readonly f8\[:\]\) must be a numpy array, got list"
    ):
        check("proposed_step", [par, good[1], [0.0] * 4, good[3]])
    with pytest.raises(TypeError, match="argument 1 .* must be a C-contiguous float64 array of 1 dimension.*int64"):
        check("proposed_step", [par, np.zeros(STATE_SIZE, dtype=np.int64), good[2], good[3]])
    with pytest.raises(TypeError, match="argument 3 .*contiguous: False"):
        check("proposed_step", [par, good[1], good[2], np.zeros(24)[::2]])
    frozen = np.zeros(STATE_SIZE)
    frozen.flags.writeable = False
    with pytest.raises(TypeError, match="argument 1 .* is written by the kernel, but the array is read-only"):
        check("proposed_step", [par, frozen, good[2], good[3]])
    with pytest.raises(TypeError, match="4 arguments declared, 3 given"):
        check("proposed_step", good[:3])
    with pytest.raises(TypeError, match=r"argument 1 \(i8\) must be a scalar, got ndarray"):
        CONTROLLER_KERNELS.check_arguments("smooth_sign", [0.5, np.zeros(1), 1.0, 1.0])
    with pytest.raises(TypeError, match=r"argument 1 \(f8\[:,:\]\) must be a C-contiguous float64 array of 2"):
        DOPRI5_KERNELS.check_arguments("stage_state", [1, np.zeros(7), 0.1, np.zeros(2), np.zeros(2)])


def test_a_failed_build_warns_with_its_log_and_falls_back_to_the_jit(tmp_path, monkeypatch):
    monkeypatch.setenv("COSIM_KERNEL_BUILD_DIR", str(tmp_path))
    broken = AotModule(
        "cartpendulum_broken_test_kernels",
        table="controller.kernels",
        sources=("controller.kernels",),
        exports={"no_such_kernel": ("f8", ("f8",))},
    )
    with pytest.warns(
        RuntimeWarning, match=r"building the compiled kernels 'cartpendulum_broken_test_kernels' failed"
    ) as caught:
        loaded = broken.load()
    assert loaded is kernels  # numba's JIT of the same source
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the failure is not tried again, nor warned again, by this process
        assert broken.load() is kernels
    message = str(caught[0].message)
    log = tmp_path / "cartpendulum_broken_test_kernels-failed.log"
    assert str(log) in message and "no_such_kernel" in log.read_text()
    assert "using numba's JIT instead" in message
    # nothing half-built is left where a later load would find it
    assert not broken.path().exists()
    assert broken.ensure_built() is False  # what a parent does before starting children: no raise
    monkeypatch.setenv("COSIM_KERNELS", "jit")
    assert broken.ensure_built() is True  # nothing to build for the JIT
    assert sorted(p.name for p in tmp_path.iterdir() if not p.name.startswith(".")) == [log.name]


def test_the_build_key_follows_every_source_and_the_exports():
    a = AotModule("x", table="controller.kernels", sources=("controller.kernels",), exports={"f": ("f8", ("f8",))})
    b = AotModule(
        "x", table="controller.kernels", sources=("controller.kernels", "controller.kernel_layout"), exports=a.exports
    )
    c = AotModule("x", table="controller.kernels", sources=a.sources, exports={"f": ("f8", ("i8",))})
    assert len({a.key(), b.key(), c.key()}) == 3
    assert a.key() == AotModule("x", table="controller.kernels", sources=a.sources, exports=dict(a.exports)).key()


def test_unknown_kernel_types_are_refused():
    broken = AotModule("y", table="controller.kernels", sources=(), exports={"f": ("f8", ("f4[:]",))})
    with pytest.raises(ValueError, match="unknown kernel type 'f4\\[:\\]'"):
        broken.check_arguments("f", [np.zeros(1, dtype=np.float32)])


def test_inside_a_program_embedding_python_it_runs_the_jit_instead_of_launching_the_program(tmp_path, monkeypatch):
    # an exported controller FMU's Python inside another tool: sys.executable is that tool
    monkeypatch.setenv("COSIM_KERNEL_BUILD_DIR", str(tmp_path))
    monkeypatch.setattr("sys.executable", "/opt/vendor/bin/simulator")
    fresh = AotModule("cartpendulum_embedded_test", table="controller.kernels", sources=(), exports={})
    with pytest.warns(
        RuntimeWarning, match=r"needs a Python interpreter to run; sys.executable is '/opt/vendor/bin/simulator'"
    ):
        assert fresh.load() is kernels
    assert not any(p.name.startswith("cartpendulum_embedded_test-") for p in tmp_path.iterdir())


@pytest.mark.slow
def test_a_build_publishes_a_loadable_module_and_leaves_nothing_in_tmpdir(tmp_path, monkeypatch):
    # numba.pycc's compiler check leaves temp.c/temp.o folders in TMPDIR: the build gets its own
    monkeypatch.setenv("COSIM_KERNEL_BUILD_DIR", str(tmp_path / "kernels"))
    tmpdir = tmp_path / "tmpdir"
    tmpdir.mkdir()
    monkeypatch.setenv("TMPDIR", str(tmpdir))
    small = AotModule(
        "cartpendulum_small_test_kernels",
        table="controller.kernels",
        sources=("controller.kernels", "controller.kernel_layout"),
        exports={"smooth_sign": ("f8", ("f8", "i8", "f8", "f8"))},
    )
    # earlier builds of this module (older sources): the two newest stay beside the new one
    import os

    kept_dir = tmp_path / "kernels"
    earlier = [kept_dir / f"{small.name}-{i:016x}" for i in range(4)]
    for age, folder in enumerate(earlier):
        folder.mkdir(parents=True)
        (folder / "module.so").write_bytes(b"old")
        os.utime(folder, (1e9 + age, 1e9 + age))  # earlier[3] the newest of them
    other = kept_dir / "cartpendulum_other_kernels-0123456789abcdef"
    other.mkdir()
    assert small.ensure_built() is True
    assert list(tmpdir.iterdir()) == []
    assert sorted(p.name for p in kept_dir.iterdir() if not p.name.startswith(".")) == sorted(
        [small.path().parent.name, earlier[3].name, earlier[2].name, other.name]
    )
    other.rmdir()
    assert [p.name for p in small.path().parent.iterdir()] == [small.path().name]  # the module alone
    compiled = small.load()
    assert compiled is not kernels and compiled.__name__ == small.name
    for y in (-2.0, -1e-3, 0.0, 0.4, 3.0):
        assert compiled.smooth_sign(y, 0, 2.5, 0.1) == kernels.smooth_sign(y, 0, 2.5, 0.1)


def test_a_prebuilt_folder_is_used_only_for_a_build_of_the_same_key(tmp_path, monkeypatch):
    import shutil

    import controller.aot as aot
    import controller.build_cache as build_cache

    monkeypatch.setattr(build_cache, "_PREBUILT_DIRS", [])
    built = CONTROLLER_KERNELS.path()
    other = tmp_path / "other"  # a build of other sources (another key): never used
    (other / f"{CONTROLLER_KERNELS.name}-0000000000000000").mkdir(parents=True)
    shutil.copy2(built, other / f"{CONTROLLER_KERNELS.name}-0000000000000000" / built.name)
    aot.add_prebuilt_dir(other)
    assert CONTROLLER_KERNELS.prebuilt_path() is None
    same = tmp_path / "same"
    (same / built.parent.name).mkdir(parents=True)
    shutil.copy2(built, same / built.parent.name / built.name)
    aot.add_prebuilt_dir(same)
    aot.add_prebuilt_dir(same)  # once is enough
    assert aot.prebuilt_dirs() == [other, same]
    assert CONTROLLER_KERNELS.prebuilt_path() == same / built.parent.name / built.name


_LOAD_BESIDE_A_BROKEN_READY_BUILD = """
import json, sys, warnings
import controller.aot as aot
from controller.kernel_layout import CONTROLLER_KERNELS

aot.add_prebuilt_dir(sys.argv[1])
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    module = CONTROLLER_KERNELS.load()
print(json.dumps({"file": module.__file__, "warnings": [str(w.message) for w in caught]}))
"""


def test_a_ready_build_that_does_not_load_warns_and_the_machines_own_build_is_used(tmp_path):
    """A ready build from another machine (an exported FMU's) that this one cannot load, e.g.
    built against a newer C library: a warning, then this machine's own build, not a crash."""
    import json
    import os
    import subprocess
    import sys

    built = CONTROLLER_KERNELS.path()
    (tmp_path / built.parent.name).mkdir()
    (tmp_path / built.parent.name / built.name).write_bytes(b"\x7fELF not a library")
    done = subprocess.run(
        [sys.executable, "-c", _LOAD_BESIDE_A_BROKEN_READY_BUILD, str(tmp_path)],
        capture_output=True,
        text=True,
        env={**os.environ, "COSIM_KERNEL_BUILD_DIR": str(built.parent.parent)},
        check=True,
    )
    answer = json.loads(done.stdout.strip().splitlines()[-1])
    assert answer["file"] == str(built)
    assert len(answer["warnings"]) == 1 and "does not load here" in answer["warnings"][0]
