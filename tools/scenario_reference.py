"""Write docs/scenario-reference.md from the scenario specification (cosim/scenario/spec.py).

``python tools/scenario_reference.py`` rewrites the page; ``--check`` only says whether it
is up to date (exit 1 if not). tests/scenario/test_scenario_spec.py runs the check.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "scenario-reference.md"


def main(argv: list[str] | None = None) -> int:
    sys.path.insert(0, str(ROOT))
    from cosim.scenario.spec import reference_markdown

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if the page is not up to date")
    args = parser.parse_args(argv)
    text = reference_markdown()
    if args.check:
        current = PAGE.read_text(encoding="utf-8") if PAGE.is_file() else ""
        if current != text:
            print(f"{PAGE}: out of date; run python tools/scenario_reference.py", file=sys.stderr)
            return 1
        return 0
    PAGE.write_text(text, encoding="utf-8")
    print(PAGE)
    return 0


if __name__ == "__main__":
    sys.exit(main())
