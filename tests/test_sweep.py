"""Sweeps: parallel runs, the on-disk cache and resuming, errors recorded per case, Dask."""

import os
import pathlib
import uuid

import mpsflow as mf
import numpy as np
import pytest
from mpsflow.sweep import Table, case_key, describe, summary

TANKS = [{"case": "hydrostatic_tank", "spacing": 0.04, "depth": d, "width": 0.24, "dt": 2e-3, "until": 0.04} for d in (0.08, 0.12, 0.16)]


def marked(sim):
    """Result function that leaves a marker file per run (in $MPSFLOW_TEST_MARKERS): counts the
    cases that actually ran, whichever process ran them."""
    folder = pathlib.Path(os.environ["MPSFLOW_TEST_MARKERS"])
    (folder / uuid.uuid4().hex).write_text(repr(sim.time))
    fluid = sim.fluid
    return {"fluid": int(fluid.sum()), "p_max": float(sim.pressure[fluid].max()), "time": sim.time}


@pytest.fixture
def markers(tmp_path, monkeypatch):
    folder = tmp_path / "markers"
    folder.mkdir()
    monkeypatch.setenv("MPSFLOW_TEST_MARKERS", str(folder))
    return folder


def test_sweep_runs_in_processes_caches_and_resumes_running_only_what_is_missing(tmp_path, markers):
    cache = tmp_path / "cache"
    rows = mf.sweep(TANKS, processes=2, cache=cache, function=marked)
    assert isinstance(rows, Table) and len(rows) == 3
    assert len(os.listdir(markers)) == 3
    assert [r["depth"] for r in rows] == [0.08, 0.12, 0.16]  # in the order given
    assert [r["fluid"] for r in rows] == [12, 18, 24]  # 6 columns × depth / l0
    assert all(r["error"] is None and r["cached"] is False for r in rows)
    assert rows.column("p_max")[0] < rows.column("p_max")[2]  # deeper water, higher pressure
    assert len(list(cache.glob("*.json"))) == 3
    # again: everything from the cache, nothing runs
    again = mf.sweep(TANKS, processes=2, cache=cache, function=marked)
    assert len(os.listdir(markers)) == 3
    assert all(r["cached"] for r in again)
    assert [{k: v for k, v in r.items() if k != "cached"} for r in again] == [{k: v for k, v in r.items() if k != "cached"} for r in rows]
    # an interrupted sweep: one result missing → only that case runs
    (cache / f"{rows[1]['key']}.json").unlink()
    resumed = mf.sweep(TANKS, processes=2, cache=cache, function=marked)
    assert len(os.listdir(markers)) == 4
    assert [r["cached"] for r in resumed] == [True, False, True]
    assert resumed[1]["p_max"] == rows[1]["p_max"]  # deterministic: the same result again
    # a half-written (corrupt) cache file is not trusted: the case runs again
    (cache / f"{rows[2]['key']}.json").write_text('{"key": ')
    assert [r["cached"] for r in mf.sweep(TANKS, processes=1, cache=cache, function=marked)] == [True, True, False]


def test_cache_key_depends_on_the_case_the_function_and_is_stable():
    a = describe(TANKS[0])
    assert case_key(a, marked) == case_key(dict(reversed(list(a.items()))), marked)  # key order: no matter
    assert case_key(a, marked) != case_key(a, summary)
    assert case_key(a) != case_key(describe(TANKS[1]))
    assert len(case_key(a)) == 64


def test_an_unstable_case_is_recorded_in_its_row_and_the_sweep_goes_on(tmp_path):
    cases = [
        {"case": "dam_break", "spacing": 0.04, "until": 0.05},
        {"case": "dam_break", "spacing": 0.04, "until": 0.05, "speed_limit": 1e-3},  # fails its health check
    ]
    rows = mf.sweep(cases, processes=2, cache=tmp_path)
    assert rows[0]["error"] is None and rows[0]["time"] == pytest.approx(0.05, abs=0.01)
    assert rows[1]["error"].startswith("UnstableError:")
    assert "time" not in rows[1]
    # the failure is deterministic: cached like a result
    assert [r["cached"] for r in mf.sweep(cases, processes=1, cache=tmp_path)] == [True, True]


def test_scene_files_and_cases_sweep_with_their_probes():
    case = mf.scenefile.load("dam_break")
    case.scene.spacing, case.until = 0.03, 0.05  # a tiny dam break (the file's boxes are whole spacings of 0.03 m)
    rows = mf.sweep([case, {"file": "hydrostatic_tank", "until": 0.02}], processes=1)
    assert rows[0]["case"] == "dam_break" and rows[0]["error"] is None
    assert rows[0]["front.front"] == pytest.approx(rows[0]["front"])  # the probe and summary() agree
    assert rows[0]["front"] > 0.14  # the column (0.15 m) has started to collapse
    assert rows[1]["depth.h"] == pytest.approx(0.2, abs=0.01)


def test_bad_cases_are_rejected_before_anything_runs():
    with pytest.raises(mf.InvalidParameterError):
        mf.sweep([TANKS[0], {"case": "no_such_case", "until": 1}])
    with pytest.raises(mf.InvalidParameterError):
        mf.sweep([{"case": "hydrostatic_tank"}])  # no end time
    with pytest.raises(mf.InvalidParameterError):
        mf.sweep([{"case": "porous_channel", "medium": mf.media.GRAVEL_1, "until": 1}])  # media by name


def test_frame_when_pandas_is_installed():
    pd = pytest.importorskip("pandas")
    rows = mf.sweep(TANKS[:1], processes=1)
    frame = rows.frame()
    assert isinstance(frame, pd.DataFrame) and frame.loc[0, "fluid"] == 12


def test_sweep_on_a_dask_cluster_gives_the_local_results(tmp_path, markers):
    distributed = pytest.importorskip("dask.distributed")
    local = mf.sweep(TANKS[:2], processes=1, function=marked)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        rows = mf.sweep(TANKS[:2], scheduler=cluster.scheduler_address, cache=tmp_path / "c", function=marked)
        assert len(os.listdir(markers)) == 4
        assert [r["p_max"] for r in rows] == [r["p_max"] for r in local]
        assert not any(r["cached"] for r in rows)
        with distributed.Client(cluster) as client:  # a connected client works too; the cache holds
            again = mf.sweep(TANKS[:2], scheduler=client, cache=tmp_path / "c", function=marked)
        assert all(r["cached"] for r in again) and len(os.listdir(markers)) == 4
    assert np.isfinite([r["p_max"] for r in rows]).all()
