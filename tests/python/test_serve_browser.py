"""Issue 14 in a real browser: `clothtool serve` and its page in headless Chromium
(Debian's /usr/bin/chromium, driven by Python Playwright; scripts/test.sh installs both).

Desktop mode: choose sequence 01, start recording, drag corner c0 onto the cloth centre
with the mouse, lower it with the wheel, release, stop. The take must validate and the
state check must say FO_1C was reached. A screenshot of the page goes to the test's
temporary folder (and to docs/img/serve.png with CLOTHTOOL_UPDATE_SCREENSHOT=1).

The XR test runs the same page under the `iwer` WebXR emulation runtime (npm, installed
by scripts/test.sh into .test-deps/): an emulated controller pinches a grasp point with
its trigger and moves it; the take shows the point held and moved.

The binary is $CLOTHTOOL_BIN, else target/debug/clothtool.
"""

import json
import os
import re
import shutil
import subprocess
import threading
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CHROMIUM = Path("/usr/bin/chromium")
IWER = Path(os.environ.get("CLOTHTOOL_IWER", ROOT / ".test-deps/node_modules/iwer/build/iwer.min.js"))

# Not an importorskip: the test extra (pyproject.toml) installs Playwright, so a missing
# one is a broken setup, not a reason to skip. Only a Chromium that could not be
# installed skips.
import playwright.sync_api as playwright_sync  # noqa: E402
if not CHROMIUM.exists():
    if os.environ.get("CLOTHTOOL_REQUIRE_BROWSER"):
        raise RuntimeError("/usr/bin/chromium is missing (scripts/test.sh installs it)")
    pytest.skip(
        "/usr/bin/chromium is missing and could not be installed (scripts/test.sh runs "
        "apt-get install chromium as root)",
        allow_module_level=True,
    )


def clothtool_bin() -> Path:
    env = os.environ.get("CLOTHTOOL_BIN")
    if env:
        return Path(env)
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    binary = target / "debug" / "clothtool"
    if not binary.exists():
        subprocess.run(["cargo", "build", "--bin", "clothtool"], cwd=ROOT, check=True)
    return binary


@pytest.fixture()
def server(tmp_path):
    """`clothtool serve` on a free port; yields (url, takes folder)."""
    out = tmp_path / "takes"
    proc = subprocess.Popen(
        [str(clothtool_bin()), "serve", "--port", "0", "--out", str(out)],
        stderr=subprocess.PIPE,
        text=True,
    )
    url = None
    for _ in range(50):
        line = proc.stderr.readline()
        m = re.search(r"open (http://\S+)", line)
        if m:
            url = m.group(1)
            break
        if not line and proc.poll() is not None:
            break
    assert url, "clothtool serve did not print its URL"
    # Keep reading its stderr, so a full pipe never blocks the server.
    threading.Thread(target=proc.stderr.read, daemon=True).start()
    yield url, out
    proc.terminate()
    proc.wait(timeout=10)


@pytest.fixture()
def browser():
    with playwright_sync.sync_playwright() as p:
        b = p.chromium.launch(
            executable_path=str(CHROMIUM),
            headless=True,
            args=["--no-sandbox", "--enable-unsafe-swiftshader", "--use-angle=swiftshader"],
        )
        yield b
        b.close()


def js(page, expr):
    return page.evaluate(expr)


def wait(page, cond, timeout=15000):
    page.wait_for_function(cond, timeout=timeout)


def open_page(browser, url, init_script=None):
    page = browser.new_page(viewport={"width": 960, "height": 640})
    errors = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    if init_script:
        page.add_init_script(init_script)
    page.goto(url)
    wait(page, "window.__clothtool && __clothtool.state.frames > 10 && __clothtool.state.role === 'control'")
    return page, errors


def start_recording(page, sequence="1"):
    page.select_option("#sequence", sequence)
    wait(page, f"__clothtool.state.status.sequence === {sequence}")
    page.click("#record")
    wait(page, "__clothtool.state.status.recording === true")


def stop_recording(page, by_script=False):
    if by_script:
        # After an emulated XR session, the emulator's overlay covers the page.
        js(page, "document.getElementById('record').click()")
    else:
        page.click("#record")
    wait(page, "__clothtool.state.saved.length > 0", timeout=20000)
    return js(page, "__clothtool.state.saved[__clothtool.state.saved.length - 1]")


def run_cli(*args):
    return subprocess.run([str(clothtool_bin()), *map(str, args)], capture_output=True, text=True)


def test_desktop_mode_folds_a_corner_onto_the_centre(server, browser, tmp_path):
    url, out = server
    page, errors = open_page(browser, url)
    start_recording(page)
    # The cloth has settled on the table: find c0 and the centre on screen.
    c0 = js(page, "__clothtool.screenOfWorld(__clothtool.state.grasp[0])")
    hit = js(page, f"document.elementFromPoint({c0[0]}, {c0[1]}).id")
    assert hit == "view", f"c0 is under the panel at {c0}"
    page.mouse.move(*c0)
    page.mouse.down()
    wait(page, "__clothtool.state.holders[0] === 1")
    # Target: 92 % of the way to the cloth centre (as the scripted corner fold), at the
    # height the held hand moves on.
    target = js(
        page,
        """(() => {
        const s = __clothtool.state, h = __clothtool.hands[0];
        const n = s.positions.length / 3; const c = [0, 0, 0];
        for (let i = 0; i < n; i++) for (let k = 0; k < 3; k++) c[k] += s.positions[3 * i + k] / n;
        const p = s.grasp[0];
        const z = h.baseZ;
        return [p[0] + 0.92 * (c[0] - p[0]), p[1] + 0.92 * (c[1] - p[1]), z];
      })()""",
    )
    goal = js(page, f"__clothtool.screenOfWorld({json.dumps(target)})")
    steps = 40
    for i in range(1, steps + 1):
        u = i / steps
        page.mouse.move(c0[0] + u * (goal[0] - c0[0]), c0[1] + u * (goal[1] - c0[1]))
        page.wait_for_timeout(40)
    # Arrive, then lower it to 1 cm above the point's height and let go.
    wait(page, f"Math.hypot(__clothtool.hands[0].pos[0] - {target[0]}, __clothtool.hands[0].pos[1] - {target[1]}) < 0.01")
    for _ in range(3):
        page.mouse.wheel(0, 100)
        page.wait_for_timeout(150)
    page.wait_for_timeout(500)
    page.mouse.up()
    wait(page, "__clothtool.state.verdicts.length > 0", timeout=20000)
    verdict = js(page, "__clothtool.state.verdicts[__clothtool.state.verdicts.length - 1]")
    page.screenshot(path=str(tmp_path / "serve.png"))
    if os.environ.get("CLOTHTOOL_UPDATE_SCREENSHOT") == "1":
        shutil.copy(tmp_path / "serve.png", ROOT / "docs/img/serve.png")
    saved = stop_recording(page)
    assert saved["complete"] is True
    assert not errors, errors
    rec = out / "01_1PC_1PC_1PC_1PC_00.xml"
    assert rec.is_file() and (out / "01_1PC_1PC_1PC_1PC_00.jsonl").is_file()
    v = run_cli("validate", rec)
    assert v.returncode == 0, v.stdout + v.stderr
    c = run_cli("check", "--json", rec)
    intervals = json.loads(c.stdout)[0]["intervals"]
    fo_1c = [i for i in intervals if i["intended"] == "FO_1C"]
    assert fo_1c and fo_1c[0]["reached"] is True, f"{c.stdout}\npage verdict: {verdict}"
    # One fold of the four-fold sequence: the check names the states the take never
    # shows as not reached, so it exits 1 for them and for nothing else.
    done = [i for i in intervals if i["intended"] in ("FL", "FO_1C")]
    rest = [i for i in intervals if i["intended"] not in ("FL", "FO_1C")]
    assert all(i["reached"] is True for i in done), c.stdout
    assert [i["intended"] for i in rest] == ["FO_2C", "FO_3C", "FO_S"], c.stdout
    assert all(i["reached"] is False and "not in the recording" in i["note"] for i in rest), c.stdout
    assert c.returncode == 1, c.stdout


@pytest.mark.skipif(not IWER.exists() and not os.environ.get("CLOTHTOOL_REQUIRE_BROWSER"), reason=f"the iwer WebXR emulator is not installed at {IWER} (scripts/test.sh installs it with npm)")
def test_xr_mode_under_webxr_emulation_pinches_and_moves_a_point(server, browser):
    url, out = server
    init = IWER.read_text() + """;
      const d = new IWER.XRDevice(IWER.metaQuest3);
      d.installRuntime({ forceInstall: true });
      window.__xrdev = d;"""
    page, errors = open_page(browser, url, init_script=init)
    wait(page, "!document.getElementById('xr').disabled")
    start_recording(page)
    page.click("#xr")
    wait(page, "window.__clothtoolXR && __clothtool.state.xr === true")
    # Put the right controller's grip on corner c1 (grasp point 1). The emulated
    # controller's grip space sits at a fixed offset from the position we set: measure
    # it once (in the table frame, as the page reports the grip) and aim with it.
    offset = [0.0, 0.0, 0.0]

    def move_right(table_point):
        aim = [table_point[k] - offset[k] for k in range(3)]
        xr = js(page, f"__clothtoolXR.xrFromTable({json.dumps(aim)})")
        js(page, f"(() => {{ const c = __xrdev.controllers.right; c.position.set({xr[0]}, {xr[1]}, {xr[2]}); c.quaternion.set(0, 0, 0, 1); }})()")

    def grip_near(point, tol=0.005):
        wait(page, f"Math.hypot(...__clothtool.state.controllers[1].pos.map((v, k) => v - {json.dumps(point)}[k])) < {tol}")

    start = js(page, "__clothtool.state.grasp[1]")
    probe = [start[0], start[1], start[2] + 0.2]
    move_right(probe)
    page.wait_for_timeout(500)
    grip = js(page, "__clothtool.state.controllers[1].pos")
    offset = [grip[k] - probe[k] for k in range(3)]
    move_right(start)
    grip_near(start)
    js(page, "__xrdev.controllers.right.updateButtonValue('trigger', 1)")
    wait(page, "__clothtool.state.holders[1] === 2")
    # Lift and carry it 10 cm towards the centre, in small steps.
    for i in range(1, 31):
        u = i / 30
        move_right([start[0] - 0.1 * u, start[1] + 0.1 * u, start[2] + 0.05 * min(1, 3 * u)])
        page.wait_for_timeout(50)
    page.wait_for_timeout(300)
    moved = js(page, "__clothtool.state.grasp[1]")
    js(page, "__xrdev.controllers.right.updateButtonValue('trigger', 0)")
    page.wait_for_timeout(500)
    js(page, "__clothtoolXR.session.end()")
    wait(page, "__clothtool.state.xr === false")
    saved = stop_recording(page, by_script=True)
    assert saved["complete"] is True
    assert not errors, errors
    assert ((moved[0] - start[0]) ** 2 + (moved[1] - start[1]) ** 2) ** 0.5 > 0.08, (start, moved)
    rec = out / "01_1PC_1PC_1PC_1PC_00.xml"
    v = run_cli("validate", rec)
    assert v.returncode == 0, v.stdout + v.stderr
    held = _held_positions(rec)
    assert held, "no frame of the take has c1 held by the right hand"
    dist = ((held[-1][0] - held[0][0]) ** 2 + (held[-1][1] - held[0][1]) ** 2) ** 0.5
    assert dist > 0.08, held


def _held_positions(rec: Path):
    """c1's (x, y, z) in every frame of a clothtool XML take where the right hand holds it."""
    import xml.etree.ElementTree as ET

    out = []
    for frame in ET.parse(rec).getroot().iter("frame"):
        for g in frame.iter("grasp_point"):
            if g.get("id") == "1" and g.get("held") == "right":
                out.append((float(g.get("x")), float(g.get("y")), float(g.get("z"))))
    return out
