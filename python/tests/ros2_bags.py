"""ROS 2 recordings written with the official MCAP writers (`mcap` and
`mcap-ros2-support`, from PyPI), independent of vsphere: the inputs of
test_recordings.py and the seeds of the `mcap_frames` fuzz target
(scripts/fuzz-seeds.py)."""

from pathlib import Path
from typing import Iterable, List, Optional, Tuple

import numpy as np
from mcap.writer import CompressionType
from mcap_ros2.writer import Writer

TIME = """int32 sec
uint32 nanosec"""

HEADER = """builtin_interfaces/Time stamp
string frame_id"""

SEPARATOR = "=" * 80


def _definition(body: str) -> str:
    return "\n".join(
        [
            body,
            SEPARATOR,
            "MSG: std_msgs/Header",
            HEADER,
            SEPARATOR,
            "MSG: builtin_interfaces/Time",
            TIME,
        ]
    )


IMAGE_DEFINITION = _definition(
    """std_msgs/Header header
uint32 height
uint32 width
string encoding
uint8 is_bigendian
uint32 step
uint8[] data"""
)

COMPRESSED_DEFINITION = _definition(
    """std_msgs/Header header
string format
uint8[] data"""
)

STRING_DEFINITION = "string data"

FRAME_ID = "camera_optical_frame"


def stamp(k: int) -> Tuple[int, int]:
    """Frame k's header stamp, increasing: seconds in 2023, nanoseconds that
    use all nine digits."""
    return 1_700_000_000 + k, (k * 123_456_789 + 7) % 1_000_000_000


def header(k: int) -> dict:
    sec, nanosec = stamp(k)
    return {"stamp": {"sec": sec, "nanosec": nanosec}, "frame_id": FRAME_ID}


def raw_message(k: int, grey: np.ndarray, encoding: str) -> dict:
    """A sensor_msgs/msg/Image of the 8-bit grey frame in `encoding`, with
    rows padded to a multiple of 8 bytes, as some drivers send them."""
    h, w = grey.shape
    if encoding == "mono8":
        pixels = grey[:, :, None]
    elif encoding == "mono16":
        pixels = (grey.astype(np.uint16) * 257).astype(">u2")[:, :, None].view(np.uint8)
    elif encoding in ("rgb8", "bgr8"):
        pixels = np.repeat(grey[:, :, None], 3, axis=2)
    elif encoding in ("rgba8", "bgra8"):
        pixels = np.concatenate(
            [np.repeat(grey[:, :, None], 3, axis=2), np.full((h, w, 1), 255, np.uint8)], axis=2
        )
    else:  # an encoding vsphere does not read: bytes of the right length
        pixels = np.repeat(grey[:, :, None], 2, axis=2)
    row = pixels.reshape(h, -1)
    step = -(-row.shape[1] // 8) * 8
    padded = np.zeros((h, step), np.uint8)
    padded[:, : row.shape[1]] = row
    return {
        "header": header(k),
        "height": h,
        "width": w,
        "encoding": encoding,
        "is_bigendian": 1 if encoding == "mono16" else 0,
        "step": step,
        "data": padded.tobytes(),
    }


def compressed_message(k: int, data: bytes, format: str) -> dict:
    return {"header": header(k), "format": format, "data": data}


def write_bag(
    path: Path,
    topics: Iterable[Tuple[str, str, List[dict]]],
    chunk_size: int = 1024 * 1024,
    compression: CompressionType = CompressionType.ZSTD,
) -> Path:
    """Write `topics`, each (name, kind, messages) with kind `image`,
    `compressed` or `string`, interleaved frame by frame, log time = the
    header stamp."""
    definitions = {
        "image": ("sensor_msgs/msg/Image", IMAGE_DEFINITION),
        "compressed": ("sensor_msgs/msg/CompressedImage", COMPRESSED_DEFINITION),
        "string": ("std_msgs/msg/String", STRING_DEFINITION),
    }
    topics = list(topics)
    with open(path, "wb") as f:
        writer = Writer(f, chunk_size=chunk_size, compression=compression)
        schemas = {}
        for _, kind, _ in topics:
            if kind not in schemas:
                schemas[kind] = writer.register_msgdef(*definitions[kind])
        longest = max(len(messages) for _, _, messages in topics)
        for k in range(longest):
            for name, kind, messages in topics:
                if k < len(messages):
                    message = messages[k]
                    sec, nanosec = (
                        (message["header"]["stamp"]["sec"], message["header"]["stamp"]["nanosec"])
                        if "header" in message
                        else stamp(k)
                    )
                    t = sec * 1_000_000_000 + nanosec
                    writer.write_message(name, schemas[kind], message, log_time=t, publish_time=t)
        writer.finish()
    return path


def write_rosbag2_folder(folder: Path, files: List[Tuple[str, int]], storage: str = "mcap") -> None:
    """A rosbag2 metadata.yaml beside `files` (name, message count), as
    `ros2 bag record -s mcap` writes it."""
    names = "\n".join(f"    - {name}" for name, _ in files)
    total = sum(n for _, n in files)
    (folder / "metadata.yaml").write_text(
        f"""rosbag2_bagfile_information:
  version: 5
  storage_identifier: {storage}
  duration:
    nanoseconds: 13000000000
  starting_time:
    nanoseconds_since_epoch: 1700000000000000007
  message_count: {total}
  topics_with_message_count:
    - topic_metadata:
        name: /camera/image_raw
        type: sensor_msgs/msg/Image
        serialization_format: cdr
        offered_qos_profiles: ""
      message_count: {total}
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
{names}
  files: []
"""
    )


def read_pngs(folder: Path) -> List[np.ndarray]:
    """The sequence's frames 000000.png … in order, as 8-bit grey (Pillow)."""
    from PIL import Image

    frames = sorted(p for p in folder.glob("*.png") if p.stem != "desired")
    return [np.asarray(Image.open(p).convert("L")) for p in frames]


def encode(grey: np.ndarray, format: str, quality: Optional[int] = None) -> bytes:
    """The frame as PNG or JPEG bytes (Pillow)."""
    import io

    from PIL import Image

    out = io.BytesIO()
    if format == "png":
        Image.fromarray(grey).save(out, format="PNG")
    else:
        Image.fromarray(grey).save(out, format="JPEG", quality=quality or 95)
    return out.getvalue()
