"""clothtool.dask on a real local cluster: two worker processes, one thread each."""

import os

import numpy as np
import pytest

import clothtool
import clothtool.dask

distributed = pytest.importorskip("distributed")


@pytest.fixture(scope="module")
def client():
    cluster = distributed.LocalCluster(
        processes=True, n_workers=2, threads_per_worker=1, dashboard_address=None,
        env=clothtool.dask.worker_env(1),
    )
    with distributed.Client(cluster) as c:
        yield c
    cluster.close()


@pytest.fixture(scope="module")
def four_files(demo_xml, tmp_path_factory):
    """The demo recording and three variants (moved cloth), so files differ."""
    rec = clothtool.read(demo_xml)
    folder = tmp_path_factory.mktemp("dask")
    paths = []
    for k in range(4):
        path = folder / f"rec_{k}.xml"
        positions = rec.positions + np.float32(0.01 * k)
        clothtool.write(path, clothtool.Recording(
            rec.header, positions, t_ns=rec.t_ns, triangles=rec.triangles,
            grasped=rec.grasped,
        ))
        paths.append(path)
    return folder, paths


def test_cluster_result_equals_the_single_process_one(client, four_files):
    folder, paths = four_files
    # Both tasks ran on worker processes with the variable set.
    envs = client.run(lambda: os.environ.get("RAYON_NUM_THREADS"))
    assert len(envs) == 2 and set(envs.values()) == {"1"}
    local = clothtool.extract_dgli([folder])
    remote = clothtool.dask.extract_dgli([folder], client=client)
    assert remote["files"] == local["files"] == [str(p) for p in paths]
    for key in ("recording", "frame", "time", "grasp_state", "features"):
        assert remote[key].dtype == local[key].dtype, key
        np.testing.assert_array_equal(remote[key], local[key], key)
    assert remote["columns"] == local["columns"]
    assert remote["failures"] == []


def test_cluster_reports_failed_files_like_the_local_call(client, four_files, tmp_path):
    _, paths = four_files
    bad = tmp_path / "bad.xml"
    bad.write_text("<broken")
    with pytest.raises(clothtool.FeatureError, match="bad.xml"):
        clothtool.dask.extract_dgli([paths[0], bad], client=client)
    skipped = clothtool.dask.extract_dgli([paths[0], bad], client=client, errors="skip")
    local = clothtool.extract_dgli([paths[0], bad], errors="skip")
    np.testing.assert_array_equal(skipped["features"], local["features"])
    assert [f for f, _ in skipped["failures"]] == [str(bad)]


def test_simulate_bag_writes_one_episode_per_task(client, tmp_path):
    jobs = [dict(name=f"ep_{k}.xml", trace=None, seed=k, duration=0.3) for k in range(2)]
    out = clothtool.dask.simulate_bag(jobs, tmp_path).compute()
    assert [o["path"] for o in out] == [str(tmp_path / j["name"]) for j in jobs]
    for job, o in zip(jobs, out):
        rec = clothtool.read(o["path"])
        local = clothtool.simulate(None, seed=job["seed"], duration=0.3)
        assert len(rec) == o["frames"] == len(local)
        np.testing.assert_array_equal(rec.positions, local.positions)


def test_generate_on_the_cluster_writes_the_files_of_one_machine(
    client, cli_generated, generate_graph, tmp_path
):
    """One task per demonstration on the two workers, then the manifest once: the same
    names and bytes as `clothtool generate` and clothtool.generate with the options."""
    from conftest import GENERATE_FILES, GENERATE_OPTIONS, folder_bytes

    out = tmp_path / "cluster"
    rows = clothtool.dask.generate(out, client=client, graph=generate_graph,
                                   **GENERATE_OPTIONS)
    mine, cli = folder_bytes(out), folder_bytes(cli_generated)
    assert sorted(mine) == sorted(cli) == sorted(GENERATE_FILES)
    for name in cli:
        assert mine[name] == cli[name], f"{name} differs from the CLI's"
    local = clothtool.generate(tmp_path / "local", graph=generate_graph, **GENERATE_OPTIONS)
    assert folder_bytes(tmp_path / "local") == mine
    for remote_row, local_row in zip(rows, local):
        assert {**remote_row, "recording": None} == {**local_row, "recording": None}
    assert remote_row["recording"] == str(out / remote_row["file"])
    assert clothtool.generate_summary(rows) == clothtool.generate_summary(local).replace(
        str(tmp_path / "local"), str(out)
    )
    # The bag has one task per demonstration.
    bag = clothtool.dask.generate_bag(tmp_path / "again", graph=generate_graph,
                                      **GENERATE_OPTIONS)
    assert bag.npartitions == 3
