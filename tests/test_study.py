"""The accuracy-cost study's machinery (mpsflow.studies.accuracy) on a tiny ladder; nothing is timed."""

import csv
import math

import numpy as np
import pytest
from mpsflow.studies import accuracy as study


def test_observed_order_recovers_a_known_order_exactly():
    h = np.array([0.02, 0.01, 0.005, 0.0025])
    for p in (1.0, 2.0, 0.5):
        assert study.observed_order(h, 3.7 * h**p) == pytest.approx(p, abs=1e-12)
    # non-finite or non-positive errors are left out, and fewer than two points give NaN
    assert study.observed_order([1, 2, 4], [1.0, float("nan"), 16.0]) == pytest.approx(2.0, abs=1e-12)
    assert math.isnan(study.observed_order([1.0], [1.0]))


def test_pareto_front_keeps_only_non_dominated_points():
    pts = [(1.0, 10.0), (2.0, 5.0), (3.0, 7.0), (4.0, 1.0), (0.5, 20.0)]
    assert study.pareto(pts) == [(0.5, 20.0), (1.0, 10.0), (2.0, 5.0), (4.0, 1.0)]


def test_ladders_cover_the_knobs():
    quick = study.ladder(quick=True)
    full = study.ladder(quick=False)
    knobs = {r["knob"] for r in full}
    assert {
        "spacing",
        "dt",
        "courant",
        "cg_tolerance",
        "preconditioner",
        "laplacian_radius",
        "viscosity_radius",
        "source_term",
        "dim",
    } <= knobs
    assert "dim" not in {r["knob"] for r in quick}  # 3-D only in the full study
    assert len(quick) < len(full)
    for case in study.CASES:
        # every ladder passes through the case's base settings, and one point is the package default
        assert any(r["settings"] == study.DEFAULTS[case] for r in full if r["case"] == case), case
        # and every case turns the CG tolerance, the default among the values, in both studies
        for runs in (quick, full):
            tolerances = [r["value"] for r in runs if r["case"] == case and r["knob"] == "cg_tolerance"]
            assert len(tolerances) >= 3 and study.DEFAULTS[case]["cg_tolerance"] in tolerances, (case, tolerances)


def test_tiny_study_writes_rows_and_files(tmp_path):
    base = dict(study.DEFAULTS["porous_channel"])
    runs = [{"case": "porous_channel", "knob": "dt", "value": dt, "settings": {**base, "dt": dt}} for dt in (1e-3, 5e-4)]
    rows = study.accuracy_study(out=str(tmp_path), progress=False, runs=runs)
    assert len(rows) == 2
    for r in rows:
        assert r["status"] == "ok"
        assert math.isfinite(r["error"]) and r["error"] > 0
        assert r["particles"] > 0 and r["steps"] > 0 and r["peak_mib"] > 0 and r["wall_s"] > 0
    assert rows[0]["default"] and not rows[1]["default"]
    # the first-order start-up error: halving Δt about halves it
    assert rows[1]["error"] < rows[0]["error"]
    for name in ("study.csv", "study.md", "convergence.md", "accuracy_cost.png"):
        assert (tmp_path / name).stat().st_size > 0
    with open(tmp_path / "study.csv") as f:
        table = list(csv.DictReader(f))
    assert [float(t["value"]) for t in table] == [1e-3, 5e-4]
    again = study.read_csv(str(tmp_path / "study.csv"))
    assert [a["error"] for a in again] == [r["error"] for r in rows]
    assert [a["settings"] for a in again] == [r["settings"] for r in rows]
    assert "porous channel" in (tmp_path / "study.md").read_text()
    assert "time step" in (tmp_path / "convergence.md").read_text()


def test_an_unstable_run_is_recorded_not_raised():
    # a dam break at a Courant number of 5 fails its health check in the first step
    out = study.measure("dam_break", {"spacing": 0.02, "courant": 5.0})
    assert out["status"].startswith("UnstableError")
    assert math.isnan(out["error"]) and "wall_s" in out


def test_study_command_is_registered():
    from mpsflow.cli import parser

    args = parser().parse_args(["study", "accuracy", "--quick", "--out", "x"])
    assert args.what == "accuracy" and args.quick and args.out == "x"
