"""Write ``models/phr.xml`` and ``models/scene.xml`` from the default parameters (``phr_sim/mjcf.py``).

    python scripts/build_model.py            # (re)write the files
    python scripts/build_model.py --check    # exit 1 if the committed files are stale

``--out DIR`` writes to (or checks) another directory.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from phr_sim.twin import model


def outputs() -> dict[str, str]:
    """The files this script writes, by name, with their text."""
    return {"phr.xml": model.robot_xml(), "scene.xml": model.scene_xml()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if the files differ from what mjcf.py builds")
    parser.add_argument("--out", type=Path, default=ROOT / "models", help="directory of the model files (default models/)")
    args = parser.parse_args(argv)
    stale = []
    for name, text in outputs().items():
        path = args.out / name
        current = path.read_text(encoding="utf-8") if path.exists() else None
        if current == text:
            continue
        if args.check:
            stale.append(name)
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text, encoding="utf-8")
            print(f"wrote {path}")
    if stale:
        print(f"stale: {', '.join(str(args.out / n) for n in stale)}; run python scripts/build_model.py", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
