"""Fixtures of the end-to-end tests: the fault-case fixture's probe (tests/fixtures/faults/probing.py)
for tests/e2e/test_faulty_fixture.py."""

from faults.probing import run_probe, run_probes, start_probe, start_probe_module  # noqa: F401
