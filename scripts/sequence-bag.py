#!/usr/bin/env python3
"""Write datasets/sequences/exp1-perspective.mcap, the committed sequence as
a ROS 2 recording, with the official writer (mcap-ros2-support): the 40
PNG files, byte for byte, as sensor_msgs/msg/CompressedImage on
/camera/image_raw/compressed, stamped as python/tests/ros2_bags.py stamps
frames, zstd chunks. Run it with the test venv's Python (`make
python-test` builds it): target/python-venv/bin/python scripts/sequence-bag.py"""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "python" / "tests"))
import ros2_bags as bags  # noqa: E402

SEQUENCE = ROOT / "datasets" / "sequences" / "exp1-perspective"


def main():
    frames = sorted(p for p in SEQUENCE.glob("*.png") if p.stem != "desired")
    messages = [bags.compressed_message(k, p.read_bytes(), "png") for k, p in enumerate(frames)]
    out = bags.write_bag(SEQUENCE.with_suffix(".mcap"),
                         [("/camera/image_raw/compressed", "compressed", messages)])
    print(f"{out.relative_to(ROOT)}: {len(messages)} frames, {out.stat().st_size} bytes")


if __name__ == "__main__":
    main()
