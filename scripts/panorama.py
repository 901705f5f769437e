#!/usr/bin/env python3
"""Write datasets/environments/courtyard.png: a grey equirectangular
panorama (1024 x 512) of an imaginary courtyard, for the renderer's
environment-map scene. Python's standard library only; deterministic.

Layout (vsphere::conventions::environment_map): the centre column looks
through the board (+z of the board frame), the top row is straight up.
Above the horizon: a sky brightening upward with soft clouds, and a ring
of building facades with rows of windows; below: paving slabs seen on a
ground plane 1.5 m below the camera.
"""
import math
import random
import struct
import sys
import zlib

W, H = 1024, 512


def write_png(path, rows):
    raw = b"".join(b"\x00" + bytes(r) for r in rows)

    def chunk(kind, data):
        c = struct.pack(">I", len(data)) + kind + data
        return c + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    png = b"\x89PNG\r\n\x1a\n"
    png += chunk(b"IHDR", struct.pack(">IIBBBBB", W, H, 8, 0, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 9))
    png += chunk(b"IEND", b"")
    with open(path, "wb") as f:
        f.write(png)


def main(path):
    rng = random.Random(20261217)
    # Buildings: (longitude from, to, roof elevation in degrees, grey).
    buildings = []
    lon = -math.pi
    while lon < math.pi:
        width = rng.uniform(0.25, 0.7)
        buildings.append((lon, lon + width, rng.uniform(12, 35), rng.randint(70, 170)))
        lon += width + rng.uniform(0.0, 0.08)
    clouds = [(rng.uniform(-math.pi, math.pi), rng.uniform(40, 75), rng.uniform(0.2, 0.5)) for _ in range(9)]
    rows = []
    for r in range(H):
        latitude = (0.5 - (r + 0.5) / H) * math.pi
        elevation = math.degrees(latitude)
        row = []
        for c in range(W):
            longitude = ((c + 0.5) / W - 0.5) * 2 * math.pi
            if latitude < 0:
                # Ground 1.5 m below: paving slabs of 0.8 m.
                t = 1.5 / math.tan(-latitude) if latitude < -1e-6 else 1e6
                x, z = t * math.sin(longitude), t * math.cos(longitude)
                slab = (math.floor(x / 0.8) + math.floor(z / 0.8)) % 2
                fade = min(1.0, t / 30.0)
                level = (95 if slab else 120) * (1 - fade) + 108 * fade
            else:
                level = 170 + 70 * math.sin(latitude)
                for clon, cel, size in clouds:
                    d = math.hypot((longitude - clon) * math.cos(latitude), math.radians(elevation - cel))
                    level += 25 * math.exp(-((d / size) ** 2))
                for lo, hi, roof, grey in buildings:
                    if lo <= longitude < hi and elevation < roof:
                        level = grey
                        # Windows: a grid of dark panes on the facade.
                        u = (longitude - lo) / (hi - lo) * 12
                        v = elevation / roof * 6
                        if 0.25 < u % 1 < 0.75 and 0.3 < v % 1 < 0.8 and v < 5.6:
                            level = grey * 0.45
                        break
            row.append(max(0, min(255, int(round(level)))))
        rows.append(row)
    write_png(path, rows)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "datasets/environments/courtyard.png")
