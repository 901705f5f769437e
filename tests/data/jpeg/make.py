"""Write the JPEG oracle files of src/jpeg.rs's tests (run from anywhere,
with Pillow: `target/python-venv/bin/python tests/data/jpeg/make.py`).

input.pgm is a 203 x 77 grey image with what the renderer's frames hold
(flat cells with sharp edges, a ramp, a smooth pattern, pixel noise from a
fixed LCG); pillow-qQ.jpg are Pillow's baseline JPEG of it at quality Q,
Pillow being libjpeg(-turbo), the codec ROS's compressed image transport
uses through OpenCV.
"""

import math
import pathlib

from PIL import Image, features

WIDTH, HEIGHT = 203, 77
HERE = pathlib.Path(__file__).resolve().parent


def pixels():
    state = 12345
    mask = (1 << 64) - 1
    out = bytearray()
    for i in range(WIDTH * HEIGHT):
        x, y = i % WIDTH, i // WIDTH
        state = (state * 6364136223846793005 + 1442695040888963407) & mask
        noise = (state >> 40) % 9 - 4
        if y < HEIGHT / 3:
            v = 40.0 if (x // 11 + y // 7) % 2 == 0 else 215.0
        elif y < 2 * HEIGHT / 3:
            v = 255.0 * x / WIDTH
        else:
            v = 128.0 + 100.0 * math.sin(x / 5.0) * math.cos(y / 9.0)
        out.append(int(min(max(v + noise, 0.0), 255.0)))
    return bytes(out)


def main():
    image = Image.frombytes("L", (WIDTH, HEIGHT), pixels())
    image.save(HERE / "input.pgm")
    for quality in (50, 90, 95):
        image.save(HERE / f"pillow-q{quality}.jpg", "JPEG", quality=quality)
    print("libjpeg", features.version("jpg"), "libjpeg-turbo", features.version("libjpeg_turbo"))


if __name__ == "__main__":
    main()
