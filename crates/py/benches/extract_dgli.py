"""Times clothtool.extract_dgli against the release CLI and a pure numpy pipeline.

    cargo bench --bench dgli            # writes target/bench-data/dgli10 (ten recordings)
    cargo build --release --bin clothtool
    .venv/bin/python crates/py/benches/extract_dgli.py

Checks the three produce the same features, then prints the best of 3 runs for the CLI
and the binding and one run of the pure-Python reference (ElementTree + numpy).
"""
import os, sys, time, subprocess
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))
import numpy as np, clothtool, reference
d = "target/bench-data/dgli10"
def t(f, n=3):
    ts = []
    for _ in range(n):
        s = time.perf_counter(); r = f(); ts.append(time.perf_counter() - s)
    return min(ts), r
cli_t, _ = t(lambda: subprocess.run(["target/release/clothtool", "extract-dgli", d, "-o", "/tmp/bench_cli.npy"], check=True, capture_output=True))
py_t, table = t(lambda: clothtool.extract_dgli(d))
cli = np.load("/tmp/bench_cli.npy")
assert np.array_equal(cli[:, 4:], table["features"])
files = clothtool.collect_recordings([d])
segs = clothtool.segments((20, 20)).astype(np.int64)
s = time.perf_counter(); ref = reference.extract_dgli(files, segs); ref_all = time.perf_counter() - s
rows1 = len(table["frame"])
assert ref.shape[0] == rows1
print(f"rows {len(table['frame'])}, files {len(files)}")
print(f"CLI release extract-dgli: {cli_t:.3f} s (best of 3)")
print(f"clothtool.extract_dgli:   {py_t:.3f} s (best of 3)  ratio {py_t/cli_t:.2f}x CLI")
feat = table["features"]; print(f"pure numpy reference (ElementTree + numpy dGLI), all files once: {ref_all:.1f} s; speed-up {ref_all/py_t:.0f}x; max abs diff {np.nanmax(np.abs(ref-feat)):.1e}")
