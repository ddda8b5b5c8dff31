#!/usr/bin/env python3
"""Regenerates the XML fixtures of the dataset tests.

valid_3x3.xml           a complete, valid format-v1 recording (3 x 3 cloth, 3 frames)
malformed/*.xml         one defect each; malformed/expected.tsv lists, per file, the
                        frame the error must name ('-' for none) and a substring of it.

Run from anywhere: python3 crates/dataset/tests/data/make_fixtures.py
"""
from pathlib import Path

HERE = Path(__file__).resolve().parent
OUT = HERE / "malformed"


def frame(i, t_ns, z=0.0015, held="none", index=None, time=None, drop_vertex=False,
          vertex_attr=None, extra_child="", right=True):
    index = i if index is None else index
    t = f'<time ns="{t_ns}" s="{t_ns / 1e9}"/>' if time is None else time
    ctrl = ('   <controller side="{side}" x="{x}" y="-0.35" z="0.3" qx="0" qy="0" qz="0" qw="1" '
            'trigger="0" grip="0" trackpad="0" tx="0" ty="0" tracked="1"/>\n')
    lines = [f'  <frame index="{index}">', f'   {t}', ctrl.format(side="left", x=-0.35).rstrip()]
    if right:
        lines.append(ctrl.format(side="right", x=0.35).rstrip())
    parts = [[0], [2], [8], [6], [1], [5], [7], [3]]
    for g, ps in enumerate(parts):
        p = ps[0]
        x, y = (p % 3) * 0.25 - 0.25, (p // 3) * 0.25 - 0.25
        h = held if g == 0 else "none"
        lines.append(f'   <grasp_point id="{g}" x="{x}" y="{y}" z="{z}" qx="0" qy="0" qz="0" qw="1" held="{h}"/>')
    if extra_child:
        lines.append(extra_child)
    lines.append("   <cloth>\n    <mesh>\n     <vertices>")
    for p in range(9):
        if drop_vertex and p == 4:
            continue
        x, y = (p % 3) * 0.25 - 0.25, (p // 3) * 0.25 - 0.25
        attrs = f'x="{x}" y="{y}" z="{z}"'
        if vertex_attr and p == 4:
            attrs = vertex_attr
        lines.append(f'<v><p {attrs}/></v>')
    lines.append("     </vertices>\n    </mesh>\n   </cloth>\n  </frame>")
    return "\n".join(lines) + "\n"


def document(frames, schema="1", decl='<?xml version="1.0" encoding="UTF-8"?>', cloth=None, frames_tag=None):
    cloth = cloth or '<cloth name="tiny" rows="3" cols="3" width="0.5" height="0.5" particles="9" radius="0.0015"/>'
    gps = [("c0", "corner", "0"), ("c1", "corner", "2"), ("c2", "corner", "8"), ("c3", "corner", "6"),
           ("m01", "edge_mid", "1"), ("m12", "edge_mid", "5"), ("m23", "edge_mid", "7"), ("m30", "edge_mid", "3")]
    head = [
        decl,
        f'<recording format="clothtool-recording" schema="{schema}" writer="clothtool 0.1.0">',
        " <header>",
        '  <units length="m" time="s" up="z"/>',
        '  <sampling rate_hz="10"/>',
        f"  {cloth}",
        "  <grasp_points>",
        *[f'   <grasp_point id="{i}" name="{n}" kind="{k}" particles="{p}"/>' for i, (n, k, p) in enumerate(gps)],
        "  </grasp_points>",
        '  <task sequence="1PC" repetition="0" seed="7">',
        '   <state label="FL"/>',
        '   <state label="FO_1C"/>',
        '   <tag key="note" value="a &amp; b"/>',
        "  </task>",
        " </header>",
        ' <topology triangles="8">0 1 4 0 4 3 1 2 5 1 5 4 3 4 7 3 7 6 4 5 8 4 8 7</topology>',
    ]
    body = frames_tag if frames_tag is not None else " <frames>\n" + "".join(frames) + " </frames>\n"
    return "\n".join(head) + "\n" + body + "</recording>\n"


def good_frames():
    return [frame(i, i * 100_000_000) for i in range(3)]


def main():
    OUT.mkdir(exist_ok=True)
    valid = document(good_frames())
    (HERE / "valid_3x3.xml").write_text(valid)
    cases = {}

    def case(name, text, frame_no, needle):
        data = text.encode() if isinstance(text, str) else text
        (OUT / name).write_bytes(data)
        cases[name] = (frame_no, needle)

    f = good_frames()
    case("truncated.xml", valid[: valid.index("<v><p", valid.index('<frame index="1"')) + 40], "1",
         "unexpected end of file")
    case("wrong_vertex_count.xml", document([f[0], frame(1, 100_000_000, drop_vertex=True), f[2]]), "1",
         "8 vertices, the header says 9")
    case("nan.xml", document([f[0], frame(1, 100_000_000, vertex_attr='x="NaN" y="0" z="0"'), f[2]]), "1",
         "not a finite")
    case("inf.xml", document([f[0], f[1], frame(2, 200_000_000, vertex_attr='x="0" y="0" z="inf"')]), "2",
         "not a finite")
    case("non_numeric.xml", document([frame(0, 0, vertex_attr='x="0" y="abc" z="0"'), f[1], f[2]]), "0",
         "is not a number")
    case("huge_number.xml", document([f[0], frame(1, 100_000_000, vertex_attr='x="1e39" y="0" z="0"'), f[2]]),
         "1", "not a finite 32-bit float")
    case("duplicate_frame.xml", document([f[0], f[1], frame(2, 200_000_000, index=1)]), "1",
         "duplicate frame index 1")
    case("missing_frame.xml", document([f[0], frame(2, 200_000_000)]), "2", "missing frames 1..2")
    case("non_monotonic_time.xml", document([f[0], f[1], frame(2, 50_000_000)]), "2", "time is not increasing")
    deep = "<a>" * 100 + "</a>" * 100
    case("deep_nesting.xml", document([f[0], frame(1, 100_000_000, extra_child=deep), f[2]]), "1",
         "nesting depth exceeds the limit")
    case("latin1.xml", document(good_frames(), decl='<?xml version="1.0" encoding="ISO-8859-1"?>'), "-",
         "wrong encoding")
    case("utf16.xml", "\ufeff".encode("utf-16-le")[:0] + valid.encode("utf-16"), "-", "UTF-16")
    bad = valid.replace('value="a &amp; b"', 'value="a \udcff b"').encode("utf-8", "surrogateescape")
    case("invalid_utf8.xml", bad, "-", "xml syntax")
    case("mismatched_tag.xml", valid.replace("</mesh>", "</mesh2>", 1), "0", "xml syntax")
    case("missing_controller.xml", document([f[0], frame(1, 100_000_000, right=False), f[2]]), "1",
         'missing <controller side="right">')
    case("missing_attribute.xml", document([f[0], frame(1, 100_000_000, vertex_attr='x="0" y="0"'), f[2]]), "1",
         "needs x, y and z")
    case("duplicate_attribute.xml",
         document([f[0], f[1].replace('trigger="0"', 'trigger="0" trigger="1"', 1), f[2]]), "1",
         "duplicate attribute `trigger`")
    case("duplicate_vertex_attribute.xml",
         document([f[0], frame(1, 100_000_000, vertex_attr='x="0" y="0" z="0" x="1"'), f[2]]), "1",
         "duplicate attribute `x`")
    case("newer_schema.xml", document(good_frames(), schema="2"), "-", "schema version 2 is newer")
    case("not_xml.xml", "this is not xml at all\n", "-", "text before the root element")
    case("empty.xml", "", "-", "empty file")
    case("huge_time.xml", document([f[0], frame(1, 0, time='<time ns="99999999999999999999999"/>'), f[2]]), "1",
         "is not a non-negative integer")
    case("trigger_out_of_range.xml",
         document([f[0], f[1].replace('trigger="0"', 'trigger="1.5"', 1), f[2]]), "1", "outside 0..1")
    case("bad_holder.xml", document([f[0], frame(1, 100_000_000, held="maybe"), f[2]]), "1",
         'held="maybe" is not none, left or right')
    case("no_frames.xml", document([], frames_tag=" <frames/>\n"), "-", "the frame list is empty")
    case("grid_mismatch.xml",
         document(good_frames(), cloth='<cloth name="t" rows="3" cols="4" width="0.5" height="0.5" particles="9" radius="0.0015"/>'),
         "-", "grid 3 x 4 does not match 9 particles")
    case("missing_header.xml", valid.replace(valid[valid.index(" <header>"):valid.index(" <topology")], ""), "-",
         "no <header> element")
    # Issue 11, items 11 and 12: accepted but invalid, or reported unclearly.
    case("nul_byte.xml", document([f[0], f[1].replace('tracked="1"', 'tracked="1" note="a\0b"', 1), f[2]]),
         "1", "NUL byte")
    gp1 = '<grasp_point id="1" name="c1"'
    case("duplicate_grasp_point_id.xml", valid.replace(gp1, '<grasp_point id="0" name="c1"'), "-",
         "duplicate grasp point id 0")
    case("zero_quaternion.xml",
         document([f[0], f[1].replace('qx="0" qy="0" qz="0" qw="1" trigger', 'qx="0" qy="0" qz="0" qw="0" trigger', 1),
                   f[2]]), "1", "zero quaternion")
    case("nan_seconds.xml", document([f[0], frame(1, 100_000_000, time='<time ns="100000000" s="NaN"/>'), f[2]]),
         "1", 'time s="NaN" is out of range')
    ns_valid = valid.replace("<recording ", '<ct:recording xmlns:ct="urn:example:other" ').replace(
        "</recording>", "</ct:recording>")
    case("namespaced_root.xml", ns_valid, "-", "namespaced root <ct:recording>")
    case("default_namespace_root.xml", valid.replace("<recording ", '<recording xmlns="urn:example:other" '), "-",
         "namespaced root <recording>")
    case("utf16_no_bom.xml", valid.encode("utf-16-le"), "-", "UTF-16 without a byte-order mark")
    case("mcap_named_xml.xml", b"\x89MCAP0\r\n" + bytes(range(64)), "-", "MCAP magic")
    case("unclosed_quote.xml", document([f[0], frame(1, 100_000_000, vertex_attr='x="0 y="0" z="0"'), f[2]]), "1",
         "inside an attribute value that opens in this tag")
    case("huge_attribute.xml",
         document([f[0], frame(1, 100_000_000, vertex_attr='x="' + "9" * 60_000 + 'x" y="0" z="0"'), f[2]]), "1",
         "(60001 bytes)")
    with open(OUT / "expected.tsv", "w") as fh:
        fh.write("# file\tframe ('-' = none)\tsubstring of the error\n")
        for name, (fr, needle) in sorted(cases.items()):
            fh.write(f"{name}\t{fr}\t{needle}\n")


if __name__ == "__main__":
    main()
