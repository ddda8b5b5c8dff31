"""An independent check of clothtool's MCAP output with the PyPI `mcap` reader.

`clothtool demo` writes an XML recording, `clothtool convert` turns it into MCAP, and
this test reads the MCAP with `mcap` (and decodes the protobuf channels with
`mcap-protobuf-support`), checking schemas, channels, message counts and contents.

The binary is $CLOTHTOOL_BIN, else target/debug/clothtool (built with cargo if missing).
Needs: pytest, mcap, mcap-protobuf-support.
"""

import json
import os
import struct
import subprocess
from pathlib import Path

import pytest
from mcap.reader import make_reader

ROOT = Path(__file__).resolve().parents[2]

EXPECTED_SCHEMAS = {
    "/cloth": ("foxglove.SceneUpdate", "protobuf", "protobuf"),
    "/controllers/left": ("foxglove.PoseInFrame", "protobuf", "protobuf"),
    "/controllers/right": ("foxglove.PoseInFrame", "protobuf", "protobuf"),
    "/controllers": ("clothtool.Controllers", "jsonschema", "json"),
    "/grasped": ("clothtool.Grasped", "jsonschema", "json"),
}
GRASP_POINTS = ["c0", "c1", "c2", "c3", "m01", "m12", "m23", "m30"]


def clothtool_bin() -> Path:
    env = os.environ.get("CLOTHTOOL_BIN")
    if env:
        return Path(env)
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    binary = target / "debug" / "clothtool"
    if not binary.exists():
        subprocess.run(["cargo", "build", "--bin", "clothtool"], cwd=ROOT, check=True)
    return binary


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("mcap")
    exe = str(clothtool_bin())
    subprocess.run([exe, "demo", "--recording-only", "--out", str(tmp / "demo")], check=True, capture_output=True)
    xml = tmp / "demo" / "corner_fold.xml"
    out = tmp / "fold.mcap"
    subprocess.run([exe, "convert", str(xml), str(out)], check=True, capture_output=True)
    info = subprocess.run([exe, "info", "--json", str(xml)], capture_output=True, text=True)
    frames = None
    if info.returncode == 0:
        try:
            doc = json.loads(info.stdout)
            entry = doc[0] if isinstance(doc, list) else doc
            frames = entry.get("frames")
        except (ValueError, AttributeError, KeyError, IndexError):
            frames = None
    if frames is None:
        frames = xml.read_text().count("<frame index=")
    return out, int(frames)


def test_schemas_channels_and_counts(recording):
    path, frames = recording
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None, "the file has a summary section"
        header = reader.get_header()
        assert header.profile == "clothtool"
        channels = {c.topic: c for c in summary.channels.values()}
        for topic, (schema, schema_encoding, message_encoding) in EXPECTED_SCHEMAS.items():
            ch = channels[topic]
            assert ch.message_encoding == message_encoding, topic
            s = summary.schemas[ch.schema_id]
            assert (s.name, s.encoding) == (schema, schema_encoding), topic
            assert len(s.data) > 0, topic
        for name in GRASP_POINTS:
            ch = channels[f"/grasp_points/{name}"]
            assert summary.schemas[ch.schema_id].name == "foxglove.PoseInFrame"
        lossless = channels["/clothtool/frame"]
        assert lossless.message_encoding == "clothtool.frame"
        assert lossless.schema_id == 0
        counts = summary.statistics.channel_message_counts
        for topic, ch in channels.items():
            if topic != "/tf":
                assert counts[ch.id] == frames, topic
        assert summary.statistics.chunk_count >= 2
        assert all(c.compression == "zstd" for c in summary.chunk_indexes)
        metadata = list(reader.iter_metadata())
        # The header first; the recording identity (known at the end) after the frames.
        assert [m.name for m in metadata] == ["clothtool.header", "clothtool.identity"]
        identity = metadata[1].metadata
        assert identity["frames"] == str(frames) and len(identity["blake3"]) == 64
        meta = metadata[0].metadata
        assert meta["schema_version"] == "1" and meta["layout_version"] == "3"
        h = json.loads(meta["header_json"])
        assert h["cloth"]["particle_count"] == 400
        # The triangles travel compressed beside the JSON (docs/format-mcap.md).
        assert h["cloth"]["triangles"] == []
        packed = bytes.fromhex(meta["triangles_zstd"])
        assert packed[:4] == b"\x28\xb5\x2f\xfd", "a zstd frame"


def test_messages_decode_and_agree(recording):
    from mcap_protobuf.decoder import DecoderFactory

    path, frames = recording
    seen = {}
    first_frame = None
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages(
            topics=["/cloth", "/controllers/right"], log_time_order=True
        ):
            seen.setdefault(channel.topic, []).append((message.log_time, decoded))
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(
            topics=["/controllers", "/grasped"], log_time_order=True
        ):
            seen.setdefault(channel.topic, []).append((message.log_time, json.loads(message.data)))
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(topics=["/clothtool/frame"]):
            first_frame = message.data
            break
    cloth = seen["/cloth"]
    assert len(cloth) == frames
    times = [t for t, _ in cloth]
    assert times == sorted(times)
    t0, scene = cloth[0]
    entity = scene.entities[0]
    assert entity.id == "cloth" and entity.frame_id == "world"
    tri = entity.triangles[0]
    assert len(tri.points) == 400
    assert len(tri.indices) == 3 * 2 * 19 * 19
    ts = entity.timestamp
    assert ts.seconds * 1_000_000_000 + ts.nanos == t0
    # The lossless layout: magic, version, then index, t_ns, n and the position planes;
    # the first frame of a chunk is a full frame (flags 0).
    assert first_frame[:4] == b"CTFR"
    version, flags, index, t_ns, n = struct.unpack_from("<HHIQI", first_frame, 4)
    assert (version, flags, index, t_ns, n) == (3, 0, 0, t0, 400)
    planes = first_frame[24 : 24 + 12 * n]
    x0 = struct.unpack("<f", bytes(planes[b * n] for b in range(4)))[0]
    assert abs(tri.points[0].x - x0) <= 2.0**-11, "display points are within half a grid step"
    controllers = [d for _, d in seen["/controllers"]]
    assert len(controllers) == frames
    assert set(controllers[0]) >= {"timestamp", "frame", "left", "right"}
    assert set(controllers[0]["left"]) >= {"trigger", "grip", "trackpad", "tracked"}
    grasped = [d for _, d in seen["/grasped"]]
    assert any(g["any"] for g in grasped) and not all(g["any"] for g in grasped)
    assert set(grasped[0]["holders"]) == set(GRASP_POINTS)
    # Grasped frames colour the cloth per vertex, released ones use one colour.
    by_time = dict(cloth)
    for (t, g) in zip([t for t, _ in seen["/grasped"]], grasped):
        colors = by_time[t].entities[0].triangles[0].colors
        assert (len(colors) == 400) == g["any"]
    assert len(seen["/controllers/right"]) == frames
