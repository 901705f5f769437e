"""`vsphere process` on ROS 2 recordings written by the official MCAP
writers (ros2_bags.py), and its `--out run.mcap` read back by the official
readers (`mcap`, `mcap-ros2-support`): nothing here is written or read by
vsphere's own MCAP code but the command under test."""

import json
import math
import subprocess
from pathlib import Path

import jsonschema
import numpy as np
import pandas as pd
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType
from mcap_ros2.reader import read_ros2_messages

import ros2_bags as bags
from conftest import BOARD, CALIB, ROOT

SEQUENCE = ROOT / "datasets" / "sequences" / "exp1-perspective"
CONFIG = ROOT / "datasets" / "scenarios" / "exp1-images-ideal.toml"
SCREW = ["vx", "vy", "vz", "wx", "wy", "wz"]


def process(cli, frames, out, *extra, check=True):
    result = subprocess.run(
        [cli, "process", "--calib", CALIB / "paper-perspective.toml", "--board", BOARD,
         "--desired", SEQUENCE / "desired.png", "--frames", frames, "--config", CONFIG,
         "--out", out, *extra],
        capture_output=True, text=True,
    )
    if check:
        assert result.returncode == 0, result.stderr
    return result


@pytest.fixture(scope="module")
def grey_frames():
    frames = bags.read_pngs(SEQUENCE)
    assert len(frames) == 40
    return frames


@pytest.fixture(scope="module")
def folder_rows(cli, tmp_path_factory):
    out = tmp_path_factory.mktemp("folder") / "rows.csv"
    process(cli, SEQUENCE, out)
    rows = pd.read_csv(out, keep_default_na=False, na_values=[""])
    assert len(rows) == 40 and (rows.status == "ok").all()
    return rows


def assert_same_velocities(rows, reference, tolerance):
    """Row for row, the same frames and screws; NaN or a missing row fails."""
    assert len(rows) == len(reference)
    a, b = rows[SCREW].to_numpy(float), reference[SCREW].to_numpy(float)
    assert np.isfinite(a).all() and np.isfinite(b).all()
    worst = float(np.max(np.abs(a - b)))
    assert worst <= tolerance, f"largest velocity difference {worst:.3e} > {tolerance:.0e}"
    return worst


def stamps_in_seconds(n):
    return [sec + nanosec / 1e9 for sec, nanosec in map(bags.stamp, range(n))]


@pytest.mark.parametrize("encoding", ["mono8", "mono16", "rgb8", "bgr8", "rgba8", "bgra8"])
def test_raw_images_give_the_folders_velocities_and_the_header_stamps(
    cli, tmp_path, grey_frames, folder_rows, encoding
):
    bag = bags.write_bag(
        tmp_path / "raw.mcap",
        [("/camera/image_raw", "image",
          [bags.raw_message(k, g, encoding) for k, g in enumerate(grey_frames)])],
    )
    out = tmp_path / "rows.csv"
    process(cli, bag, out)
    rows = pd.read_csv(out, keep_default_na=False, na_values=[""])
    assert list(rows.frame.astype(str)) == [str(k) for k in range(40)]
    assert (rows.status == "ok").all(), rows.message.tolist()
    assert_same_velocities(rows, folder_rows, 1e-9)
    # The t column is header.stamp, sec + nanosec / 1e9, to the last bit.
    assert rows.t.tolist() == stamps_in_seconds(40)


def test_compressed_images_png_exactly_and_jpeg_to_its_compression(
    cli, tmp_path, grey_frames, folder_rows
):
    png = bags.write_bag(
        tmp_path / "png.mcap",
        [("/camera/image_raw/compressed", "compressed",
          [bags.compressed_message(k, bags.encode(g, "png"), "mono8; png compressed ")
           for k, g in enumerate(grey_frames)])],
        compression=CompressionType.LZ4,
    )
    jpeg = bags.write_bag(
        tmp_path / "jpeg.mcap",
        [("/camera/image_raw/compressed", "compressed",
          [bags.compressed_message(k, bags.encode(g, "jpeg", 95), "jpeg")
           for k, g in enumerate(grey_frames)])],
        compression=CompressionType.NONE,
    )
    for bag, tolerance in [(png, 1e-9), (jpeg, 2e-3)]:
        out = tmp_path / f"{bag.stem}.csv"
        process(cli, bag, out)
        rows = pd.read_csv(out, keep_default_na=False, na_values=[""])
        assert (rows.status == "ok").all(), rows.message.tolist()
        worst = assert_same_velocities(rows, folder_rows, tolerance)
        print(f"{bag.name}: largest velocity difference {worst:.2e}")
        assert rows.t.tolist() == stamps_in_seconds(40)


@pytest.fixture(scope="module")
def mixed_bag(tmp_path_factory, grey_frames):
    """Two image topics and a non-image one, as a robot records them."""
    folder = tmp_path_factory.mktemp("mixed")
    return bags.write_bag(
        folder / "mixed.mcap",
        [
            ("/camera/image_raw", "image",
             [bags.raw_message(k, g, "rgb8") for k, g in enumerate(grey_frames)]),
            ("/camera/image_raw/compressed", "compressed",
             [bags.compressed_message(k, bags.encode(g, "png"), "png")
              for k, g in enumerate(grey_frames)]),
            ("/chatter", "string", [{"data": f"hello {k}"} for k in range(40)]),
        ],
        chunk_size=200_000,
    )


def test_a_topic_is_chosen_or_the_error_lists_the_image_topics(cli, tmp_path, mixed_bag, folder_rows):
    both = "/camera/image_raw (sensor_msgs/msg/Image), /camera/image_raw/compressed (sensor_msgs/msg/CompressedImage)"
    cases = [
        ([], "choose one with --topic"),
        (["--topic", "/chatter"], "topic /chatter is std_msgs/msg/String (cdr encoded), not an image"),
        (["--topic", "/nope"], "no topic /nope"),
    ]
    for extra, message in cases:
        result = process(cli, mixed_bag, tmp_path / "x.csv", *extra, check=False)
        assert result.returncode == 2, result.stderr
        assert message in result.stderr, result.stderr
        assert f"its image topics: {both}" in result.stderr, result.stderr
    for topic in ["/camera/image_raw", "/camera/image_raw/compressed"]:
        out = tmp_path / "rows.csv"
        process(cli, mixed_bag, out, "--topic", topic)
        rows = pd.read_csv(out, keep_default_na=False, na_values=[""])
        assert_same_velocities(rows, folder_rows, 1e-9)
    # A topic for a source that has none is a usage error too.
    result = process(cli, SEQUENCE, tmp_path / "y.csv", "--topic", "/camera/image_raw", check=False)
    assert result.returncode == 2 and "not one" in result.stderr, result.stderr


def test_a_rosbag2_folder_reads_its_files_in_order(cli, tmp_path, grey_frames, folder_rows):
    folder = tmp_path / "rosbag2_2023_11_14"
    folder.mkdir()
    messages = [bags.raw_message(k, g, "mono8") for k, g in enumerate(grey_frames)]
    bags.write_bag(folder / "rosbag2_2023_11_14_0.mcap", [("/camera/image_raw", "image", messages[:25])])
    bags.write_bag(folder / "rosbag2_2023_11_14_1.mcap", [("/camera/image_raw", "image", messages[25:])])
    bags.write_rosbag2_folder(folder, [("rosbag2_2023_11_14_0.mcap", 25), ("rosbag2_2023_11_14_1.mcap", 15)])
    out = tmp_path / "rows.csv"
    result = process(cli, folder, out)
    assert "40 frames: 40 ok" in result.stdout
    rows = pd.read_csv(out, keep_default_na=False, na_values=[""])
    assert list(rows.frame.astype(str)) == [str(k) for k in range(40)]
    assert_same_velocities(rows, folder_rows, 1e-9)
    assert rows.t.tolist() == stamps_in_seconds(40)
    # A sqlite3 bag is named as such.
    bags.write_rosbag2_folder(folder, [("rosbag2_2023_11_14_0.db3", 40)], storage="sqlite3")
    result = process(cli, folder, out, check=False)
    assert result.returncode == 2 and "storage_identifier: sqlite3" in result.stderr, result.stderr


def test_a_bag_cut_mid_chunk_keeps_the_frames_before_the_cut(cli, tmp_path, grey_frames, folder_rows):
    bag = bags.write_bag(
        tmp_path / "whole.mcap",
        [("/camera/image_raw", "image", [bags.raw_message(k, g, "mono8") for k, g in enumerate(grey_frames)])],
        chunk_size=4 * grey_frames[0].size,
    )
    # Cut inside a chunk halfway through the file, as a recorder killed mid-write leaves it.
    data = bag.read_bytes()
    with open(bag, "rb") as f:
        chunks = [(offset, length) for offset, length in _chunk_spans(f)]
    assert len(chunks) >= 5
    offset, length = chunks[len(chunks) // 2]
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: offset + length // 2])
    out = tmp_path / "rows.csv"
    result = process(cli, cut, out, check=False)
    assert result.returncode == 1, result.stderr
    rows = pd.read_csv(out, keep_default_na=False, na_values=[""])
    ok = rows[rows.status == "ok"]
    assert len(ok) >= 8, result.stderr
    assert_same_velocities(ok.reset_index(drop=True), folder_rows.iloc[: len(ok)].reset_index(drop=True), 1e-9)
    last = rows.iloc[-1]
    assert last.status == "unreadable" and "ends inside a record" in last.message, last.message
    assert "ends inside a record" in result.stderr or "unreadable" in result.stdout


def _chunk_spans(f):
    """(offset, length) of each chunk record, by the reader's chunk index."""
    reader = make_reader(f)
    summary = reader.get_summary()
    return [(c.chunk_start_offset, c.chunk_length) for c in summary.chunk_indexes]


def test_unreadable_messages_are_unreadable_rows(cli, tmp_path, grey_frames):
    messages = [bags.raw_message(k, g, "mono8") for k, g in enumerate(grey_frames[:4])]
    messages[1] = bags.raw_message(1, grey_frames[1], "yuv422")
    messages[2]["height"] = 10_000_000  # claims a 10 GB image
    messages[2]["width"] = 1_000
    bag = bags.write_bag(tmp_path / "bad.mcap", [("/camera/image_raw", "image", messages)])
    out = tmp_path / "rows.csv"
    result = process(cli, bag, out)
    rows = pd.read_csv(out, keep_default_na=False, na_values=[""])
    assert rows.status.tolist() == ["ok", "unreadable", "unreadable", "ok"]
    assert "encoding `yuv422`" in rows.message[1]
    assert "1000×10000000 px" in rows.message[2]
    assert "4 frames: 2 ok" in result.stdout


def test_the_out_mcap_is_read_by_the_official_readers(cli, tmp_path, grey_frames):
    messages = [bags.raw_message(k, g, "mono8") for k, g in enumerate(grey_frames)]
    messages[5]["encoding"] = "yuv422"  # one frame that is not ok
    bag = bags.write_bag(tmp_path / "in.mcap", [("/camera/image_raw", "image", messages)])
    out, rows_out = tmp_path / "run.mcap", tmp_path / "rows.csv"
    process(cli, bag, out)
    process(cli, bag, rows_out)
    rows = pd.read_csv(rows_out, keep_default_na=False, na_values=[""])
    ok = rows[rows.status == "ok"]
    assert len(ok) == 39

    twists = list(read_ros2_messages(str(out), topics=["/vsphere/cmd_vel"]))
    assert len(twists) == len(ok)
    for m, (_, row) in zip(twists, ok.iterrows()):
        k = int(row.frame)
        assert m.schema.name == "geometry_msgs/msg/TwistStamped"
        assert m.channel.message_encoding == "cdr"
        sec, nanosec = bags.stamp(k)
        assert (m.ros_msg.header.stamp.sec, m.ros_msg.header.stamp.nanosec) == (sec, nanosec)
        assert m.ros_msg.header.frame_id == bags.FRAME_ID
        assert m.log_time_ns == sec * 1_000_000_000 + nanosec
        twist = m.ros_msg.twist
        got = [twist.linear.x, twist.linear.y, twist.linear.z,
               twist.angular.x, twist.angular.y, twist.angular.z]
        assert all(math.isfinite(x) for x in got)
        assert got == pytest.approx(row[SCREW].to_numpy(float).tolist(), rel=1e-12, abs=1e-15)

    with open(out, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None, "the file ends with its summary"
        statuses = list(reader.iter_messages(topics=["/vsphere/status"]))
    assert len(statuses) == 40
    schema, channel, _ = statuses[0]
    assert (schema.encoding, schema.name, channel.message_encoding) == (
        "jsonschema", "vsphere/FrameStatus", "json")
    validator = jsonschema.Draft202012Validator(json.loads(schema.data))
    validator.check_schema(validator.schema)
    for (_, _, message), (_, row) in zip(statuses, rows.iterrows()):
        record = json.loads(message.data)
        validator.validate(record)
        assert record["frame"] == str(row.frame) and record["status"] == row.status
        assert record["t"] == row.t


def test_a_cut_bag_still_gives_a_whole_out_mcap(cli, tmp_path, grey_frames):
    bag = bags.write_bag(
        tmp_path / "whole.mcap",
        [("/camera/image_raw", "image", [bags.raw_message(k, g, "mono8") for k, g in enumerate(grey_frames)])],
        chunk_size=4 * grey_frames[0].size,
    )
    data = bag.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    out = tmp_path / "run.mcap"
    assert process(cli, cut, out, check=False).returncode == 1
    twists = list(read_ros2_messages(str(out), topics=["/vsphere/cmd_vel"]))
    assert 8 <= len(twists) < 40
    assert [(m.ros_msg.header.stamp.sec, m.ros_msg.header.stamp.nanosec) for m in twists] == [
        bags.stamp(k) for k in range(len(twists))]


def test_python_process_reads_a_topic_as_the_command_line_does(cli, tmp_path, mixed_bag):
    import vsphere

    out = tmp_path / "rows.jsonl"
    process(cli, mixed_bag, out, "--topic", "/camera/image_raw/compressed", "--jsonl")
    lines = [json.loads(line) for line in out.read_text().splitlines()]
    frames = vsphere.process(CALIB / "paper-perspective.toml", BOARD, SEQUENCE / "desired.png",
                             mixed_bag, CONFIG, topic="/camera/image_raw/compressed")
    assert len(frames) == 40
    got = list(frames)
    assert [g["frame"] for g in got] == [line["frame"] for line in lines]
    assert [g["t"] for g in got] == [line["t"] for line in lines]
    for g, line in zip(got, lines):
        assert g["velocity"] == pytest.approx(line["velocity"], rel=1e-12, abs=1e-15)
    with pytest.raises(vsphere.ConfigError, match="choose one with --topic"):
        vsphere.process(CALIB / "paper-perspective.toml", BOARD, SEQUENCE / "desired.png", mixed_bag)
