#!/usr/bin/env python3
"""Write the committed seeds of the `mcap_frames` fuzz target
(fuzz/seeds/mcap_frames/) with the official MCAP writers, from 16 × 12
frames: a bag per raw encoding, compressed PNG and JPEG, a bag with two
image topics and a non-image one, unchunked and lz4 bags, and a bag cut
mid-chunk. Run it with the test venv's Python (`make python-test` builds
it): target/python-venv/bin/python scripts/fuzz-seeds.py"""

import sys
from pathlib import Path

import numpy as np
from mcap.writer import CompressionType

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "python" / "tests"))
import ros2_bags as bags  # noqa: E402

OUT = ROOT / "fuzz" / "seeds" / "mcap_frames"


def frames(n=3):
    rng = np.random.default_rng(7)
    return [rng.integers(0, 256, (12, 16), dtype=np.uint8) for _ in range(n)]


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    grey = frames()
    for encoding in ["mono8", "mono16", "rgb8", "bgr8", "rgba8", "bgra8", "yuv422"]:
        bags.write_bag(OUT / f"raw-{encoding}.mcap",
                       [("/camera/image_raw", "image",
                         [bags.raw_message(k, g, encoding) for k, g in enumerate(grey)])])
    for fmt in ["png", "jpeg"]:
        bags.write_bag(OUT / f"compressed-{fmt}.mcap",
                       [("/camera/image_raw/compressed", "compressed",
                         [bags.compressed_message(k, bags.encode(g, fmt), fmt)
                          for k, g in enumerate(grey)])],
                       compression=CompressionType.LZ4)
    mixed = bags.write_bag(
        OUT / "mixed.mcap",
        [("/camera/image_raw", "image", [bags.raw_message(k, g, "mono8") for k, g in enumerate(grey)]),
         ("/camera/image_raw/compressed", "compressed",
          [bags.compressed_message(k, bags.encode(g, "png"), "png") for k, g in enumerate(grey)]),
         ("/chatter", "string", [{"data": f"hello {k}"} for k in range(3)])],
        chunk_size=512)
    bags.write_bag(OUT / "uncompressed.mcap",
                   [("/camera/image_raw", "image", [bags.raw_message(k, g, "mono8") for k, g in enumerate(grey)])],
                   compression=CompressionType.NONE)
    data = mixed.read_bytes()
    (OUT / "cut.mcap").write_bytes(data[: len(data) * 2 // 3])
    print(f"{len(list(OUT.glob('*.mcap')))} seeds in {OUT.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
