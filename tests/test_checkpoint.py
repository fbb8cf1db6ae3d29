"""Checkpoint and resume: a resumed run matches the uninterrupted one bit for bit; damaged files
raise CheckpointError; files are written atomically; an unstable run keeps what it wrote."""

from __future__ import annotations

import json
import os

import meshio
import mpsflow as mf
import numpy as np
import pytest
from mpsflow import checkpoint as cp


def snapshot(sim):
    return {
        "time": sim.time,
        "steps": sim.steps,
        "positions": sim.positions,
        "velocities": sim.velocities,
        "pressure": sim.pressure,
        "kind": sim.kind,
        "number_density": sim.number_density,
        "on_surface": sim.on_surface,
        "porosity": sim.porosity,
        "open_boundary_counts": sim.open_boundary_counts,
        "solver_stats": sim.solver_stats,
    }


def assert_identical(a, b):
    assert a.keys() == b.keys()
    for key in a:
        if isinstance(a[key], np.ndarray):
            assert a[key].dtype == b[key].dtype and a[key].shape == b[key].shape, key
            # bit for bit: the same bytes, not merely close
            assert a[key].tobytes() == b[key].tobytes(), (
                f"{key} differs: max |Δ| = {np.max(np.abs(a[key].astype(float) - b[key].astype(float)))}"
            )
        else:
            assert a[key] == b[key], key


def resume_matches(make, n, m, tmp_path):
    """Runs ``make()`` for n + m steps, and for n steps, checkpoint, load, m steps; compares."""
    straight = make().step(n + m)
    first = make().step(n)
    path = first.save_checkpoint(str(tmp_path / "run.ckpt"))
    at_save = snapshot(first)
    del first
    resumed = mf.Simulation.load_checkpoint(path)
    assert_identical(snapshot(resumed), at_save)
    resumed.step(m)
    assert_identical(snapshot(resumed), snapshot(straight))
    return straight, resumed


def test_a_resumed_dam_break_matches_the_straight_run_bit_for_bit(tmp_path):
    straight, resumed = resume_matches(lambda: mf.cases.dam_break(spacing=0.02), 40, 40, tmp_path)
    assert "shifting" in resumed.effects and "viscosity" in resumed.effects and "collision" in resumed.effects
    assert resumed.info == straight.info and resumed.parameters == straight.parameters
    assert straight.surge_front() > straight.info["L"] + 0.05, "the water moved"


def test_a_resumed_paper_seepage_run_matches_bit_for_bit(tmp_path):
    straight, resumed = resume_matches(lambda: mf.cases.paper_seepage(spacing=0.025), 30, 30, tmp_path)
    assert resumed.info["medium"] == mf.media.GRAVEL_1
    assert {"porous_resistance", "inflow", "outflow", "shifting"} <= set(resumed.effects)
    assert mf.cases.seepage_results(resumed) == mf.cases.seepage_results(straight)


@pytest.mark.parametrize(
    "make",
    [
        lambda: mf.cases.dam_break(spacing=0.04, dim=3),  # 3-D
        lambda: mf.cases.porous_channel(mf.media.GRAVEL_1, hydraulic_gradient=0.5, spacing=0.02),  # periodic, porous
        lambda: mf.cases.poiseuille(threads=2, parallel_threshold=0),  # periodic, viscous, two threads
        lambda: mf.cases.dam_break(spacing=0.01, preconditioner="two_level"),  # the two-level solver's kept storage
    ],
    ids=["dam_break_3d", "porous_channel", "poiseuille_2_threads", "two_level_solver"],
)
def test_other_resumed_runs_match_bit_for_bit(make, tmp_path):
    resume_matches(make, 15, 15, tmp_path)


def spill_over_the_outflow():
    """Porous block with water lower than the reservoir behind it, free water in front spilling
    over an outflow plane close by: particles are removed, and the reservoir topped up, every few
    steps (indices change after the checkpoint)."""
    l0 = 0.02
    scene = mf.Scene(spacing=l0, dim=2)
    thick = scene.wall_layers * l0
    scene.add_wall(mf.Box((-0.1, -thick), (0.24 + thick, 0)))
    scene.add_wall(mf.Box((0.24, 0), (0.24 + thick, 0.3)))
    scene.add_porous_zone(mf.Box((0, 0), (0.16, 0.2)), mf.Medium(0.46, 5.0, 5.0))
    scene.add_water(mf.Box((-0.06, 0), (0.16, 0.06)))
    scene.add_reservoir(mf.Box((0.16, 0), (0.24, 0.3)), level=0.16)
    scene.add_outflow(x=-0.04, side="left")
    scene.set_domain(mf.Box((-0.2, -thick - 0.3), (0.24 + thick + 0.05, 0.6)))
    return mf.Simulation(scene, dt=1e-3)


def test_a_resumed_run_with_particles_added_and_removed_after_the_checkpoint_matches_bit_for_bit(tmp_path):
    n = 60
    added, removed = spill_over_the_outflow().step(n).open_boundary_counts
    straight, _ = resume_matches(spill_over_the_outflow, n, 60, tmp_path)
    assert straight.open_boundary_counts[0] > added and straight.open_boundary_counts[1] > removed > 0


def test_run_writes_checkpoints_periodically_and_at_the_end(tmp_path):
    path = str(tmp_path / "periodic.ckpt")
    saved = []
    real = mf.Simulation.save_checkpoint

    def spy(self, p):
        saved.append(round(self.time, 9))
        return real(self, p)

    sim = mf.cases.dam_break(spacing=0.04, dt=2e-3)
    mf.Simulation.save_checkpoint = spy
    try:
        sim.run(until=0.02, checkpoint=path, checkpoint_every=0.008)
    finally:
        mf.Simulation.save_checkpoint = real
    assert saved == [0.008, 0.016, 0.02]
    resumed = mf.Simulation.load_checkpoint(path)
    assert_identical(snapshot(resumed), snapshot(sim))
    assert not [f for f in os.listdir(tmp_path) if f.endswith(".tmp")], "no temporary files left"


def test_the_checkpoint_keeps_the_scene_as_it_was_when_the_simulation_was_made(tmp_path):
    sim = mf.cases.hydrostatic_tank(spacing=0.04, depth=0.12, width=0.2)
    sim.step(3)
    sim.scene.add_water(mf.Box((0.5, 0.5), (0.6, 0.6)))  # changes nothing in the running simulation
    resumed = mf.Simulation.load_checkpoint(sim.save_checkpoint(str(tmp_path / "a.ckpt")))
    assert_identical(snapshot(resumed), snapshot(sim))
    assert len(resumed.scene.shapes) == len(sim.scene.shapes) - 1


def test_values_a_checkpoint_cannot_store_are_refused_before_anything_is_written(tmp_path):
    sim = mf.cases.hydrostatic_tank(spacing=0.04, depth=0.12, width=0.2)
    sim.info["callback"] = print
    path = tmp_path / "x.ckpt"
    with pytest.raises(mf.CheckpointError, match="info"):
        sim.save_checkpoint(str(path))
    assert not os.listdir(tmp_path)


# --- damaged files ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def good_checkpoint(tmp_path_factory):
    sim = mf.cases.dam_break(spacing=0.04, dt=2e-3).step(5)
    path = tmp_path_factory.mktemp("ckpt") / "good.ckpt"
    sim.save_checkpoint(str(path))
    return path.read_bytes()


def write(tmp_path, name, data):
    path = tmp_path / name
    path.write_bytes(data)
    return str(path)


def test_a_good_checkpoint_loads(good_checkpoint, tmp_path):
    sim = mf.Simulation.load_checkpoint(write(tmp_path, "good.ckpt", good_checkpoint))
    assert sim.steps == 5


@pytest.mark.parametrize("where", [0.1, 0.35, 0.5, 0.65, 0.9])
def test_a_flipped_byte_is_a_checkpoint_error(good_checkpoint, tmp_path, where):
    data = bytearray(good_checkpoint)
    k = int(where * len(data))
    data[k] ^= 0x5A
    path = write(tmp_path, "flipped.ckpt", bytes(data))
    try:
        sim = mf.Simulation.load_checkpoint(path)
    except mf.CheckpointError as err:
        assert "flipped.ckpt" in str(err) and err.reason
    else:
        # the byte fell in a part of a zip header that nothing reads (an extra field): the file
        # still holds exactly what was written, which the checksum over every member confirms —
        # never a silently different state
        good = mf.Simulation.load_checkpoint(write(tmp_path, "good.ckpt", good_checkpoint))
        for name in ("positions", "velocities", "pressure", "number_density"):
            assert np.array_equal(getattr(sim, name), getattr(good, name), equal_nan=True), name
        assert (sim.time, sim.steps) == (good.time, good.steps)


def test_a_changed_array_with_an_intact_zip_is_a_checksum_mismatch(good_checkpoint, tmp_path):
    # rewrite the zip with one position changed: every CRC is right, only the SHA-256 tells
    members = cp.read_members(write(tmp_path, "good.ckpt", good_checkpoint))
    members["positions"] = members["positions"].copy()
    members["positions"][0, 0] += 1e-9
    path = str(tmp_path / "tampered.ckpt")
    with open(path, "wb") as f:
        np.savez(f, **members)
    with pytest.raises(mf.CheckpointError, match="checksum mismatch"):
        mf.Simulation.load_checkpoint(path)


def test_a_truncated_file_is_a_checkpoint_error(good_checkpoint, tmp_path):
    with pytest.raises(mf.CheckpointError, match="truncated"):
        mf.Simulation.load_checkpoint(write(tmp_path, "half.ckpt", good_checkpoint[: len(good_checkpoint) // 2]))
    with pytest.raises(mf.CheckpointError):
        mf.Simulation.load_checkpoint(write(tmp_path, "empty.ckpt", b""))


def test_another_format_version_is_a_checkpoint_error(good_checkpoint, tmp_path):
    members = cp.read_members(write(tmp_path, "good.ckpt", good_checkpoint))
    meta = json.loads(members.pop("meta").tobytes())
    meta["version"] = 999
    members.pop("sha256")
    members["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    path = str(tmp_path / "future.ckpt")
    cp.write_members(path, members)  # a valid checksum: only the version is wrong
    with pytest.raises(mf.CheckpointError, match="version 999.*reads version 1"):
        mf.Simulation.load_checkpoint(path)


def test_files_that_are_not_checkpoints_are_checkpoint_errors(tmp_path):
    with pytest.raises(mf.CheckpointError, match="not a readable checkpoint"):
        mf.Simulation.load_checkpoint(write(tmp_path, "text.ckpt", b"# vtk DataFile Version 3.0\n"))
    other = str(tmp_path / "other.npz")
    np.savez(other, x=np.arange(3))
    with pytest.raises(mf.CheckpointError, match="not an mpsflow checkpoint"):
        mf.Simulation.load_checkpoint(other)
    with pytest.raises(mf.CheckpointError, match="no such file"):
        mf.Simulation.load_checkpoint(str(tmp_path / "missing.ckpt"))
    with pytest.raises(mf.InvalidParameterError, match="path"):
        mf.Simulation.load_checkpoint(None)


def test_a_pickle_in_a_checkpoint_is_never_loaded(good_checkpoint, tmp_path):
    members = cp.read_members(write(tmp_path, "good.ckpt", good_checkpoint))
    path = str(tmp_path / "pickled.ckpt")
    with open(path, "wb") as f:
        np.savez(f, **{**members, "positions": np.array([object()], dtype=object)})
    with pytest.raises(mf.CheckpointError):
        mf.Simulation.load_checkpoint(path)


# --- atomic writes --------------------------------------------------------------------------------
def test_a_failed_checkpoint_write_leaves_the_previous_checkpoint_intact(tmp_path, monkeypatch):
    sim = mf.cases.dam_break(spacing=0.04, dt=2e-3).step(2)
    path = sim.save_checkpoint(str(tmp_path / "run.ckpt"))
    before = open(path, "rb").read()
    sim.step(2)

    def broken_savez(f, **members):
        f.write(b"PK\x03\x04 half a zip")
        raise OSError("disk full")

    monkeypatch.setattr(cp.np, "savez", broken_savez)
    with pytest.raises(OSError, match="disk full"):
        sim.save_checkpoint(path)
    assert open(path, "rb").read() == before
    assert os.listdir(tmp_path) == ["run.ckpt"], "the temporary file is removed"
    monkeypatch.undo()
    assert mf.Simulation.load_checkpoint(path).steps == 2


def test_save_vtk_replaces_the_file_whole(tmp_path, monkeypatch):
    sim = mf.cases.dam_break(spacing=0.04, dt=2e-3)
    path = sim.save_vtk(str(tmp_path / "state.vtk"))
    before = open(path, "rb").read()
    sim.step(2)
    replaced = []
    real = os.replace
    monkeypatch.setattr(os, "replace", lambda a, b: (replaced.append((a, b)), real(a, b)))
    sim.save_vtk(path)
    assert replaced and replaced[0][1] == path and replaced[0][0] != path, "written elsewhere, then renamed over the file"
    assert open(path, "rb").read() != before
    np.testing.assert_array_equal(meshio.read(path).point_data["pressure"], sim.pressure)  # the state after step 2
    assert os.listdir(tmp_path) == ["state.vtk"]


# --- unstable runs --------------------------------------------------------------------------------
def test_an_unstable_run_keeps_its_last_good_state_and_the_checkpoints_written_before(tmp_path):
    # a time step far too large for the dam break: it goes unstable after a few steps
    sim = mf.cases.dam_break(spacing=0.02, dt=0.02)
    path = str(tmp_path / "run.ckpt")
    with pytest.raises(mf.SimulationUnstable) as err:
        sim.run(until=4.0, every=0.02, checkpoint=path, checkpoint_every=0.02)
    e = err.value
    assert isinstance(e, mf.UnstableError) and e.cause and e.step == sim.steps + 1
    assert e.time == pytest.approx(sim.time + sim.dt) and sim.kind[e.particle] == mf.FLUID
    assert np.isfinite(sim.positions).all() and np.isfinite(sim.velocities).all()
    # the last checkpoint is the state before the failing step: resuming from it fails the same way
    saved = mf.Simulation.load_checkpoint(path)
    assert saved.steps == sim.steps
    assert_identical(snapshot(saved), snapshot(sim))
    with pytest.raises(mf.UnstableError) as again:
        saved.step(1)
    assert (again.value.step, again.value.particle, again.value.cause) == (e.step, e.particle, e.cause)


def test_the_kept_pressure_factor_travels_with_the_checkpoint(tmp_path):
    """The default scheme keeps its MIC(0) factor for several solves (``factor_reuse``): the
    checkpoint holds it (the resumed runs above match bit for bit only because it does), and a
    formulation that factors every step keeps none."""
    sim = mf.cases.dam_break(spacing=0.02).step(5)
    state = sim._engine.state()
    assert sim.parameters["factor_reuse"] > 1 and "factor_rows" in state
    assert len(state["factor_rows"]) == len(state["factor_inv_diag"]) > 0
    members = np.load(sim.save_checkpoint(str(tmp_path / "kept.ckpt")))
    assert "factor_lower_val" in members.files and members["factor_lower_val"].dtype == np.float32
    basic = mf.cases.dam_break(spacing=0.02, formulation="mps_basic").step(5)
    assert basic.parameters["factor_reuse"] == 1 and "factor_rows" not in basic._engine.state()
