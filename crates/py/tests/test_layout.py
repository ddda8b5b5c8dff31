"""clothtool.read(path, layout=...) on a positional file with names clothtool never saw:
the grasped flags, triggers and controller poses equal an ElementTree reading of the same
file, and a profile naming a missing attribute raises an error naming the key and frame."""

import xml.etree.ElementTree as ET

import numpy as np
import pytest

import clothtool

FRAMES = 12
SIDE = 5

PROFILE = """
format = "clothtool-layout"
version = 1
name = "py-test"
[document]
frames = 2
up = "y"
[vertices]
child = [11, 0, 0]
item = 0
attrs = ["X", "Y", "Z"]
[time]
child = "Stamp"
attr = "sec"
[controllers.left]
position = { child = ["HandL", "At"], attrs = ["X", "Y", "Z"] }
rotation = { child = ["HandL", "Turn"], attrs = ["X", "Y", "Z", "W"] }
trigger = { child = "PullL", attr = "amount" }
[controllers.right]
position = { child = ["HandR", "At"], attrs = ["X", "Y", "Z"] }
rotation = { child = ["HandR", "Turn"], attrs = ["X", "Y", "Z", "W"] }
trigger = { child = "PullR", attr = "amount" }
[grasped]
child = "Holding"
item = "Hold"
attr = "state"
true = ["1"]
false = ["0"]
[grasp_points]
child = "Handles"
item = "Handle"
position = { child = "At", attrs = ["X", "Y", "Z"] }
rotation = { child = "Turn", attrs = ["X", "Y", "Z", "W"] }
"""


def _held(f, g):
    return (3 <= f < 7 and g == 1) or (8 <= f < 11 and g in (2, 6))


def _pose(name, p, q):
    return (
        f'<{name}><At X="{p[0]}" Y="{p[1]}" Z="{p[2]}"/>'
        f'<Turn W="{q[3]}" X="{q[0]}" Y="{q[1]}" Z="{q[2]}"/></{name}>'
    )


def _file():
    out = ['<?xml version="1.0"?>\n<S>\n<A/>\n<B/>\n<List>\n']
    for f in range(FRAMES):
        kids = {
            "T": f'<Stamp sec="{f * 0.1}"/>',
            "L": _pose("HandL", (-0.4 + f * 0.01, 0.3, 0.0), (0.0, 0.0, 0.0, 1.0)),
            "R": _pose("HandR", (0.6, 0.3 - f * 0.01, 0.0), (0.0, 1.0, 0.0, 0.0)),
            "l": f'<PullL amount="{0.25 + f / 64}"/>',
            "r": f'<PullR amount="{0.5 - f / 64}"/>',
            "F": "<Holding>"
            + "".join(f'<Hold n="{g}" state="{int(_held(f, g))}"/>' for g in range(8))
            + "</Holding>",
            "G": "<Handles>"
            + "".join(
                _pose("Handle", (-0.3 if g % 2 == 0 else 0.5, 0.0, g * 0.01), (0, 0, 0, 1))
                for g in range(8)
            )
            + "</Handles>",
        }
        order = "GUlFTRUrULU"
        body = "".join(kids.get(c, f'<Odd{i} q="x"/>') for i, c in enumerate(order))
        verts = "".join(
            f'<P><Q Z="{(i // SIDE) * 0.1}" X="{(i % SIDE) * 0.1}" Y="{f * 0.001}"/><N/></P>'
            for i in range(SIDE * SIDE)
        )
        out.append(f"<Fr>{body}<Cloth><M><Vs>{verts}</Vs><Side/></M></Cloth></Fr>\n")
    out.append("</List>\n</S>\n")
    return "".join(out)


@pytest.fixture()
def positional(tmp_path):
    xml = tmp_path / "odd_names.xml"
    xml.write_text(_file())
    prof = tmp_path / "odd_names.toml"
    prof.write_text(PROFILE)
    return xml, prof


def test_read_with_a_layout_matches_an_elementtree_reading(positional):
    xml, prof = positional
    rec = clothtool.read(xml, layout=prof)
    frames = list(ET.parse(xml).getroot()[2])
    assert len(rec) == len(frames) == FRAMES

    def vec(el, names):
        return [np.float32(el.attrib[n]) for n in names]

    for f, fr in enumerate(frames):
        by = {c.tag: c for c in fr}
        for side, name in enumerate(["HandL", "HandR"]):
            np.testing.assert_array_equal(
                rec.controller_positions[f, side], vec(by[name].find("At"), "XYZ")
            )
            np.testing.assert_array_equal(
                rec.controller_orientations[f, side], vec(by[name].find("Turn"), "XYZW")
            )
        assert rec.triggers[f, 0] == np.float32(by["PullL"].attrib["amount"])
        assert rec.triggers[f, 1] == np.float32(by["PullR"].attrib["amount"])
        flags = [h.attrib["state"] == "1" for h in by["Holding"]]
        # Held points are attributed to the nearer controller: even ones left (1), odd
        # ones right (2).
        want = [0 if not held else (1 if g % 2 == 0 else 2) for g, held in enumerate(flags)]
        assert rec.grasped[f].tolist() == want, f
        verts = fr[11][0][0]
        np.testing.assert_array_equal(
            rec.positions[f], [vec(v[0], "XYZ") for v in verts]
        )
        assert rec.times[f] == pytest.approx(float(by["Stamp"].attrib["sec"]))


def test_a_profile_naming_a_missing_attribute_names_key_and_frame(positional):
    xml, prof = positional
    prof.write_text(PROFILE.replace('attr = "state"', 'attr = "status"'))
    with pytest.raises(clothtool.ClothtoolError) as e:
        clothtool.read(xml, layout=prof)
    msg = str(e.value)
    assert "grasped.attr" in msg and "odd_names.xml:" in msg and "frame 0" in msg, msg
