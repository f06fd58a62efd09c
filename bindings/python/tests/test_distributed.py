"""Renders and tables on a Dask cluster (distributed.LocalCluster, two worker processes)
equal the one-process ones bit for bit: whatever the split into tasks, and when a worker
process dies mid-run (the cluster reruns its tasks). Parts of other renders are refused."""

import os

import numpy as np
import pytest

distributed = pytest.importorskip("distributed")  # scripts/python_tests.sh installs it

import multibounce as mb  # noqa: E402

ARGS = dict(scene="spheres", model="cui2023", resolution=(40, 30), seed=11)


@pytest.fixture(scope="module")
def client():
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


def test_cluster_render_equals_the_one_process_render_bit_for_bit(client):
    local = mb.render(spp=7, **ARGS)
    seen = []
    for step in (1, 3):
        image = mb.render(spp=7, client=client, passes_per_task=step, progress=lambda d, t: seen.append((d, t)), **ARGS)
        assert image.dtype == np.float32 and image.shape == (30, 40, 3)
        assert np.array_equal(image, local)
    assert seen[-1] == (3, 3) and (7, 7) in seen


def test_a_worker_lost_mid_run_costs_only_its_task(client):
    local = mb.render(spp=12, **ARGS)
    killed = []

    def kill_one(done, total):
        if done == 1 and not killed:
            address = sorted(client.scheduler_info()["workers"])[0]
            killed.append(address)
            try:
                client.run(os._exit, 1, workers=[address], wait=False)
            except Exception:  # the worker may be gone before the call returns
                pass

    image = mb.render(spp=12, client=client, passes_per_task=1, progress=kill_one, seed=11,
                      scene="spheres", model="cui2023", resolution=(40, 30))
    assert killed
    assert np.array_equal(image, local)


def test_parts_of_other_renders_and_overlapping_parts_are_refused():
    a = mb.render_part("spheres", 0, 2, model="single", resolution=(16, 12), seed=1)
    b = mb.render_part("spheres", 2, 4, model="single", resolution=(16, 12), seed=2)
    with pytest.raises(ValueError, match="another render"):
        mb.merge_parts([a, b])
    c = mb.render_part("spheres", 1, 3, model="single", resolution=(16, 12), seed=1)
    with pytest.raises(ValueError, match="overlaps"):
        mb.merge_parts([a, c])
    image, passes = mb.merge_parts([mb.render_part("spheres", 2, 4, model="single", resolution=(16, 12), seed=1), a])
    assert passes == 4
    assert np.array_equal(image, mb.render("spheres", spp=4, model="single", resolution=(16, 12), seed=1))
    with pytest.raises(ValueError, match="not a part"):
        mb.merge_parts([b"garbage"])


def test_cluster_tables_equal_the_one_process_tables_bit_for_bit(client):
    families = ("conductor", "lobe")
    local = mb.tables(families, quick=True, effort=0.05, seed=4)
    assert "albedo_ggx" in local or any(k.startswith("albedo") for k in local)
    seen = []
    cluster = mb.tables(families, quick=True, effort=0.05, seed=4, client=client, jobs_per_task=5,
                        progress=lambda d, t: seen.append(t))
    assert sorted(cluster) == sorted(local) and seen
    for name, (values, stderr) in local.items():
        assert values.shape == cluster[name][0].shape
        assert np.array_equal(values, cluster[name][0]) and np.array_equal(stderr, cluster[name][1]), name
    with pytest.raises(ValueError, match="family"):
        mb.tables(("metal",), quick=True)

