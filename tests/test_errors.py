"""The exceptions, made by the binding: their hierarchy, attributes, typed causes, messages and
pickling (a dask sweep sends them between processes)."""

import pickle

import mpsflow as mf
import pytest
from mpsflow import _core, errors


def test_the_classes_are_the_bindings_and_form_one_hierarchy():
    for name in ("MpsError", "InvalidParameterError", "UnstableError", "CheckpointError", "Cause"):
        assert getattr(mf, name) is getattr(errors, name) is getattr(_core, name), name
        assert getattr(_core, name).__module__ == "mpsflow._core"
    assert errors.SimulationUnstable is mf.SimulationUnstable is mf.UnstableError
    assert issubclass(mf.MpsError, Exception)
    assert issubclass(mf.InvalidParameterError, mf.MpsError) and issubclass(mf.InvalidParameterError, ValueError)
    assert issubclass(mf.UnstableError, mf.MpsError) and issubclass(mf.UnstableError, RuntimeError)
    assert issubclass(mf.CheckpointError, mf.MpsError)
    assert not issubclass(mf.CheckpointError, (ValueError, RuntimeError))
    assert not issubclass(mf.InvalidParameterError, RuntimeError) and not issubclass(mf.UnstableError, ValueError)


def test_attributes_and_messages_of_exceptions_made_in_python():
    e = errors.invalid("dt", -1.0, "a time step > 0 s")
    assert (str(e), e.name, e.value, e.allowed) == ("dt = -1.0 is not allowed: a time step > 0 s", "dt", "-1.0", "a time step > 0 s")
    assert str(mf.InvalidParameterError("just a message")) == "just a message"
    assert mf.InvalidParameterError("m").name == ""
    u = mf.UnstableError("went unstable", step=4, time=0.5, particle=7, cause="why")
    assert (str(u), u.step, u.time, u.particle, u.cause, u.kind) == ("went unstable", 4, 0.5, 7, "why", None)
    assert (mf.UnstableError("m").step, mf.UnstableError("m").particle, mf.UnstableError("m").cause) == (0, -1, "")
    c = mf.CheckpointError("/tmp/run.ckpt", "no such file")
    assert (str(c), c.path, c.reason) == ("checkpoint '/tmp/run.ckpt': no such file", "/tmp/run.ckpt", "no such file")
    assert str(mf.MpsError("plain")) == "plain"
    with pytest.raises(TypeError):
        mf.CheckpointError("/tmp/run.ckpt")  # the reason is required, as before


def test_an_invalid_option_from_the_engine_names_it():
    with pytest.raises(mf.InvalidParameterError) as err:
        mf.cases.dam_break(spacing=0.02, cg_kernel="nonsense")
    e = err.value
    assert (e.name, e.value) == ("cg_kernel", "nonsense")
    assert str(e) == f"cg_kernel = nonsense is not allowed: {e.allowed}"


def unstable(sim, steps=200):
    with pytest.raises(mf.UnstableError) as err:
        sim.step(steps)
    return err.value


def test_a_courant_violation_is_a_typed_cause():
    # a time step far too large for the dam break (as in test_inputs): particles cross more than a
    # spacing per step
    sim = mf.cases.dam_break(spacing=0.02, dt=0.02)
    e = unstable(sim)
    assert isinstance(e.cause, mf.Cause)
    assert e.kind == e.cause.kind == "courant"
    assert e.cause.limit == 1.0 and e.cause.courant > 1.0
    assert e.cause.fields == {"courant": e.cause.courant, "limit": 1.0}
    # str(e) as before: step, time, particle, then the cause's message
    assert str(e) == f"run went unstable at step {e.step} (t = {e.time:.6f} s), particle {e.particle}: {e.cause}"
    assert str(e.cause) == f"moved {e.cause.courant:.3f} spacings in one step (Courant number above 1); reduce dt"
    assert sim.kind[e.particle] == mf.FLUID
    with pytest.raises(AttributeError, match="no field"):
        _ = e.cause.speed


def test_a_failed_pressure_solve_is_a_solver_cause_naming_its_unknown():
    # one CG iteration to a tolerance it cannot reach in one: the first step fails in the solver
    sim = mf.cases.dam_break(spacing=0.02, cg_max_iterations=1, cg_tolerance=1e-14)
    e = unstable(sim, 1)
    assert (e.step, sim.steps) == (1, 0)
    c = e.cause
    assert (c.kind, c.solver, c.iterations, c.tolerance) == ("solver", "not_converged", 1, 1e-14)
    assert 0 <= c.row < c.unknowns < len(sim.kind) and c.relative_residual > 1e-14
    # the particle is the unknown's (an unknown is a fluid or wall particle)
    assert sim.kind[e.particle] in (mf.FLUID, mf.WALL)
    assert str(c).startswith("pressure solver failed: CG did not reach the relative tolerance 1.0e-14 in 1 iterations")


def test_equal_causes_compare_equal():
    a = [unstable(mf.cases.dam_break(spacing=0.02, dt=0.02)) for _ in range(2)]
    assert a[0].cause == a[1].cause and hash(a[0].cause) == hash(a[1].cause)
    assert a[0].cause != mf.Cause("courant", "another message", a[0].cause.fields)
    assert a[0].cause != str(a[0].cause)


def test_exceptions_and_causes_survive_pickling():
    e = unstable(mf.cases.dam_break(spacing=0.02, dt=0.02))
    made = [
        e,
        errors.invalid("dt", -1.0, "a time step > 0 s"),
        mf.CheckpointError("/tmp/run.ckpt", "checksum mismatch"),
        mf.UnstableError("m", 1, 0.1, 2, "a string cause"),
        mf.MpsError("plain"),
    ]
    for original in made:
        copy = pickle.loads(pickle.dumps(original))
        assert type(copy) is type(original)
        assert str(copy) == str(original) and copy.args == original.args
    copy = pickle.loads(pickle.dumps(e))
    assert (copy.step, copy.time, copy.particle, copy.cause, copy.kind) == (e.step, e.time, e.particle, e.cause, "courant")
    assert isinstance(copy.cause, mf.Cause) and copy.cause.fields == e.cause.fields
    c = pickle.loads(pickle.dumps(made[2]))
    assert (c.path, c.reason) == ("/tmp/run.ckpt", "checksum mismatch")
    i = pickle.loads(pickle.dumps(made[1]))
    assert (i.name, i.value, i.allowed) == ("dt", "-1.0", "a time step > 0 s")
