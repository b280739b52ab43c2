"""Write the README's stills: the paper's robot and the closed-gait mounting at ``home``.

    MUJOCO_GL=egl python scripts/render_stills.py [--out docs/figures]

writes ``phr.png`` (default parameters) and ``closed_gait.png`` (the ``closed_gait`` design),
640x480, from the trunk-tracking camera of :mod:`phr_sim.twin.render`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from phr_sim import params as params_mod
from phr_sim.twin import render
from phr_sim.twin.twin import Twin

ROOT = Path(__file__).resolve().parents[1]

#: (file name, parameter file or None for the paper's robot, caption)
STILLS = (("phr.png", None, "PHR, the paper's mounting (home)"),
          ("closed_gait.png", params_mod.design_path("closed_gait"), "PHR, closed_gait design (home)"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "figures", help="folder for the PNGs")
    args = parser.parse_args()
    for name, params_file, caption in STILLS:
        twin = Twin(params=params_mod.load(params_file))
        path = render.still(twin, args.out / name, caption=caption)
        print(f"wrote {path} ({path.stat().st_size / 1024:.0f} KiB)")


if __name__ == "__main__":
    main()
