"""examples/plot_dgli.py runs and writes a PNG."""

import pathlib
import subprocess
import sys


def test_plot_example_writes_a_png(tmp_path, demo_xml):
    script = pathlib.Path(__file__).resolve().parents[3] / "examples" / "plot_dgli.py"
    out = tmp_path / "dgli.png"
    proc = subprocess.run([sys.executable, str(script), str(demo_xml), "-o", str(out)],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    assert "wrote" in proc.stdout
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert out.stat().st_size > 10_000
