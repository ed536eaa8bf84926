"""The README's Python example runs as written (extracted from README.md)."""

import re
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def _python_example() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("## From Python", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert len(blocks) == 1, "the README's 'From Python' section has one python block"
    return blocks[0]


def test_readme_python_example_runs(tmp_path, monkeypatch, fmu2_path, capsys):
    code = _python_example()
    assert 8 <= len([line for line in code.splitlines() if line.strip()]) <= 16
    monkeypatch.chdir(tmp_path)
    (tmp_path / "scenarios").symlink_to(ROOT / "scenarios")
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)
    df = namespace["df"]
    assert len(df) == 1001 and df["time"].iloc[-1] == 1.0
    # the controller object was used: u = H_PAPER e on every row but the last (held)
    from controller import H_PAPER

    e = df[["e_d", "e_theta", "e_d_dot", "e_theta_dot"]].to_numpy()
    H = np.asarray(H_PAPER, dtype=float).reshape(4)
    assert np.allclose(df["u"].to_numpy()[:-1], [float(H @ row) for row in e[:-1]], rtol=1e-13, atol=1e-13)
    assert (tmp_path / "results" / "my-controller" / "timeseries.csv").is_file()
    assert "e_theta" in capsys.readouterr().out


def test_import_cosim_is_light():
    import subprocess
    import sys

    code = (
        "import sys, cosim; "
        "print(sorted(m for m in ('numpy', 'fmpy', 'scipy', 'cosim.run.scenario_run') if m in sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        cwd=ROOT,
        env={"PYTHONPATH": str(ROOT), "PATH": ""},
    ).stdout
    assert out.strip() == "[]"
    import cosim

    assert cosim.load_scenario.__module__ == "cosim.scenario.loader" and cosim.Master.__name__ == "Master"
