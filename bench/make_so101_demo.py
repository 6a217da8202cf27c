"""Write the built-in SO-101 demo episode: a SYNTHETIC LeRobot v3.0 dataset folder.

``src/armsync/scenarios/data/so101-demo`` holds one 20 s episode at 30 fps of the smooth
joint motion of :func:`armsync.recording.lerobot.synthetic_motion` (degrees, LeRobot's
SO-101 feature names). Its ``README.md`` and ``meta/info.json`` (key ``armsync``) say that
it is synthetic, not recorded on a robot. Run: ``./dev python bench/make_so101_demo.py``.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from armsync.recording import lerobot

ROOT = Path(__file__).resolve().parents[1] / "src/armsync/scenarios/data/so101-demo"

if __name__ == "__main__":
    shutil.rmtree(ROOT, ignore_errors=True)
    lerobot.write_synthetic(ROOT, version="v3.0", episodes=1, fps=30, seconds=20.0)
    print(f"wrote {ROOT}")
