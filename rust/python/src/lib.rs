//! Python binding of mpsflow-core: converts and validates, nothing else. The physics is in the core.

use mpsflow_core::kernel::Packing;
use mpsflow_core::options::{FORMULATIONS, OptionKind, OptionValue};
use mpsflow_core::pressure::ic0::FactorArrays;
use mpsflow_core::pressure::solver::KeptFactorState;
use mpsflow_core::pressure::solver::SolveStats;
use mpsflow_core::scene::SceneDescription;
use mpsflow_core::simulation::State;
use mpsflow_core::{Kind, MpsError, Parameters, Scene, probes};
use nalgebra::SVector;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString};

mod errors;
use errors::to_py;

fn invalid(name: &str, value: impl std::fmt::Display, allowed: &str) -> PyErr {
    Python::attach(|py| to_py(py, MpsError::invalid(name, value, allowed)))
}

/// Reads an (N, D) float array into vectors, checking its shape.
fn vectors<const D: usize>(name: &str, a: &PyReadonlyArray2<'_, f64>, rows: Option<usize>) -> PyResult<Vec<SVector<f64, D>>> {
    let shape = a.shape();
    if shape[1] != D || rows.is_some_and(|n| n != shape[0]) {
        let want = rows.map_or("N".to_string(), |n| n.to_string());
        return Err(invalid(name, format!("an array of shape {:?}", shape), &format!("shape ({want}, {D})")));
    }
    let a = a.as_array();
    Ok(a.rows().into_iter().map(|r| SVector::<f64, D>::from_iterator(r.iter().copied())).collect())
}

fn to_array2<'py, const D: usize>(py: Python<'py>, v: &[SVector<f64, D>]) -> Bound<'py, PyArray2<f64>> {
    let flat: Vec<f64> = v.iter().flat_map(|x| x.iter().copied()).collect();
    Array2::from_shape_vec((v.len(), D), flat).expect("shape").into_pyarray(py)
}

/// A Python value as the core's [`OptionValue`]: bool before int (Python's `True` is an `int`),
/// then str, integers (anything with `__index__`; one too large for i64 as a float), floats
/// (anything with `__float__`), sequences of floats; anything else as its `str()`.
fn option_value(v: &Bound<'_, PyAny>) -> PyResult<OptionValue> {
    if let Ok(b) = v.extract::<bool>() {
        return Ok(OptionValue::Bool(b));
    }
    if let Ok(s) = v.cast::<PyString>() {
        return Ok(OptionValue::Text(s.to_cow()?.into_owned()));
    }
    if let Ok(i) = v.extract::<i64>() {
        return Ok(OptionValue::Int(i));
    }
    if let Ok(x) = v.extract::<f64>() {
        return Ok(OptionValue::Float(x));
    }
    if let Ok(xs) = v.extract::<Vec<f64>>() {
        return Ok(OptionValue::Vector(xs));
    }
    Ok(OptionValue::Other(v.str()?.to_string()))
}

fn option_to_py<'py>(py: Python<'py>, v: &OptionValue) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        OptionValue::Bool(b) => b.into_pyobject(py)?.to_owned().into_any(),
        OptionValue::Int(i) => i.into_pyobject(py)?.into_any(),
        OptionValue::Float(x) => x.into_pyobject(py)?.into_any(),
        OptionValue::Text(s) | OptionValue::Other(s) => s.as_str().into_pyobject(py)?.into_any(),
        OptionValue::Vector(xs) => PyList::new(py, xs.iter().copied())?.into_any(),
    })
}

/// The core's parameters of `dt` and the keyword options (names, defaults and rules are the
/// core's: `Parameters::from_options`).
/// The keyword options as the core's (name, value) pairs.
fn option_values(options: Option<&Bound<'_, PyDict>>) -> PyResult<Vec<(String, OptionValue)>> {
    let mut given = Vec::new();
    if let Some(o) = options {
        for (key, value) in o.iter() {
            given.push((key.extract::<String>()?, option_value(&value)?));
        }
    }
    Ok(given)
}

fn parameters<const D: usize>(py: Python<'_>, dt: f64, options: Option<&Bound<'_, PyDict>>) -> PyResult<Parameters<D>> {
    Parameters::<D>::from_options(dt, &option_values(options)?).map_err(|e| to_py(py, e))
}

fn parameters_dict<'py, const D: usize>(py: Python<'py>, p: &Parameters<D>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, value) in p.to_options() {
        d.set_item(name, option_to_py(py, &value)?)?;
    }
    Ok(d)
}

/// The options of `Simulation(**options)` in `dim` dimensions, in the order the engine applies
/// them: a list of dicts with name, group, type ("float", "int", "bool", "choice", "vector"),
/// allowed (the names of a choice, else what a value must be), meanings (name → what it is, for a
/// choice), default (of the "standard" formulation), defaults (formulation → default; None where
/// the option is not in use), requires (e.g. "pressure_model='constraint'", or None) and doc.
#[pyfunction]
#[pyo3(signature = (dim=2))]
fn option_schema<'py>(py: Python<'py>, dim: usize) -> PyResult<Bound<'py, PyList>> {
    fn build<'py, const D: usize>(py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let out = PyList::empty(py);
        for o in Parameters::<D>::OPTIONS {
            let d = PyDict::new(py);
            d.set_item("name", o.name)?;
            d.set_item("group", o.group)?;
            d.set_item("type", o.kind.name())?;
            match o.kind {
                OptionKind::Choice(names) => {
                    d.set_item("allowed", names.iter().map(|(n, _)| *n).collect::<Vec<_>>())?;
                    let meanings = PyDict::new(py);
                    for (n, what) in names {
                        meanings.set_item(n, what)?;
                    }
                    d.set_item("meanings", meanings)?;
                }
                _ => {
                    d.set_item("allowed", o.allowed)?;
                    d.set_item("meanings", py.None())?;
                }
            }
            let defaults = PyDict::new(py);
            for (f, _) in FORMULATIONS {
                defaults.set_item(f, o.default_in(f).map(|v| option_to_py(py, &v)).transpose()?)?;
            }
            d.set_item("default", defaults.get_item(FORMULATIONS[0].0)?)?;
            d.set_item("defaults", defaults)?;
            d.set_item(
                "requires",
                o.requires.map(|r| if r.value == "True" { r.option.to_string() } else { format!("{}='{}'", r.option, r.value) }),
            )?;
            d.set_item("doc", o.doc)?;
            out.append(d)?;
        }
        Ok(out)
    }
    match dim {
        2 => build::<2>(py),
        3 => build::<3>(py),
        other => Err(invalid("dim", other, "2 or 3")),
    }
}

/// The parameters `Simulation(scene, dt, **options)` runs with in `dim` dimensions, as
/// `Simulation.parameters` gives them (before `speed_limit` 0 is derived from the scene); raises
/// what the engine raises for an invalid option.
#[pyfunction]
#[pyo3(signature = (dim, dt, **options))]
fn resolve_parameters<'py>(py: Python<'py>, dim: usize, dt: f64, options: Option<&Bound<'py, PyDict>>) -> PyResult<Bound<'py, PyDict>> {
    match dim {
        2 => parameters_dict(py, &parameters::<2>(py, dt, options)?),
        3 => parameters_dict(py, &parameters::<3>(py, dt, options)?),
        other => Err(invalid("dim", other, "2 or 3")),
    }
}

enum Engine {
    D2(mpsflow_core::Simulation<2>),
    D3(mpsflow_core::Simulation<3>),
}

/// Runs `$body` with `$s` bound to the simulation of either dimension (`D` is its dimension).
macro_rules! with_sim {
    ($engine:expr, $s:ident, $body:expr) => {
        match $engine {
            Engine::D2($s) => {
                #[allow(dead_code)]
                const D: usize = 2;
                $body
            }
            Engine::D3($s) => {
                #[allow(dead_code)]
                const D: usize = 3;
                $body
            }
        }
    };
}

/// The scene dict of `mpsflow.Scene.description()` as the core's [`SceneDescription`] (serde).
fn scene_description(scene: &Bound<'_, PyAny>) -> PyResult<SceneDescription> {
    pythonize::depythonize(scene).map_err(|e| invalid("scene", e, "a scene description (mpsflow.Scene.description())"))
}

/// A velocity profile as numpy arrays: (coordinate, velocity, count) per bin.
type Profile<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<u64>>);

/// The engine: a simulation of one scene with fixed parameters.
#[pyclass(module = "mpsflow._core")]
struct Simulation {
    engine: Engine,
}

#[pymethods]
impl Simulation {
    #[new]
    #[pyo3(signature = (scene, dt, **options))]
    fn new(py: Python<'_>, scene: &Bound<'_, PyAny>, dt: f64, options: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let description = scene_description(scene)?;
        let given = option_values(options)?;
        let engine = match description.dim {
            2 => Engine::D2(mpsflow_core::Simulation::from_description(&description, dt, &given).map_err(|e| to_py(py, e))?),
            3 => Engine::D3(mpsflow_core::Simulation::from_description(&description, dt, &given).map_err(|e| to_py(py, e))?),
            other => return Err(invalid("dim", other, "2 or 3")),
        };
        Ok(Simulation { engine })
    }

    /// Advances `n` steps with the GIL released; Ctrl-C stops between steps.
    fn step(&mut self, py: Python<'_>, n: u64) -> PyResult<()> {
        for _ in 0..n {
            let engine = &mut self.engine;
            let result = py.detach(|| with_sim!(engine, s, s.step()));
            result.map_err(|e| to_py(py, e))?;
            py.check_signals()?;
        }
        Ok(())
    }

    /// Steps until the simulated time reaches `end` (an adaptive step lands on it), GIL released;
    /// Ctrl-C stops between steps.
    fn advance_to(&mut self, py: Python<'_>, end: f64) -> PyResult<()> {
        if !end.is_finite() {
            return Err(invalid("until", end, "a finite time in seconds"));
        }
        while !with_sim!(&self.engine, s, s.reached(end)) {
            let engine = &mut self.engine;
            let result = py.detach(|| with_sim!(engine, s, s.step_towards(end)));
            result.map_err(|e| to_py(py, e))?;
            py.check_signals()?;
        }
        Ok(())
    }

    #[getter]
    fn dim(&self) -> usize {
        with_sim!(&self.engine, _s, D)
    }
    #[getter]
    fn time(&self) -> f64 {
        with_sim!(&self.engine, s, s.time())
    }
    #[getter]
    fn steps(&self) -> u64 {
        with_sim!(&self.engine, s, s.steps())
    }
    #[getter]
    fn dt(&self) -> f64 {
        with_sim!(&self.engine, s, s.parameters().time.dt)
    }
    #[getter]
    fn spacing(&self) -> f64 {
        with_sim!(&self.engine, s, s.spacing())
    }
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        with_sim!(&self.engine, s, to_array2(py, &s.particles.position))
    }
    #[getter]
    fn velocities<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        with_sim!(&self.engine, s, to_array2(py, &s.particles.velocity))
    }
    #[getter]
    fn pressure<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        with_sim!(&self.engine, s, s.particles.pressure.clone().into_pyarray(py))
    }
    #[getter]
    fn kind<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u8>> {
        with_sim!(&self.engine, s, s.particles.kind.iter().map(|&k| k as u8).collect::<Vec<u8>>().into_pyarray(py))
    }
    #[getter]
    fn number_density<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        with_sim!(&self.engine, s, s.number_density().to_vec().into_pyarray(py))
    }
    #[getter]
    fn porosity<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        with_sim!(&self.engine, s, s.porosity().into_pyarray(py))
    }
    #[getter]
    fn on_surface<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        with_sim!(&self.engine, s, s.on_surface().to_vec().into_pyarray(py))
    }
    #[getter]
    fn effects(&self) -> Vec<&'static str> {
        with_sim!(&self.engine, s, s.effects().names())
    }
    #[getter]
    fn parameters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        with_sim!(&self.engine, s, parameters_dict(py, s.parameters()))
    }
    /// n0 and λ of both radii.
    #[getter]
    fn kernel<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let (a, b) = with_sim!(&self.engine, s, s.kernels());
        let d = PyDict::new(py);
        d.set_item("n0", a.n0)?;
        d.set_item("lambda", a.lambda)?;
        d.set_item("n0_laplacian", b.n0)?;
        d.set_item("lambda_laplacian", b.lambda)?;
        Ok(d)
    }
    #[getter]
    fn solver_stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let st = with_sim!(&self.engine, s, s.last_solve());
        let d = PyDict::new(py);
        d.set_item("iterations", st.iterations)?;
        d.set_item("relative_residual", st.relative_residual)?;
        d.set_item("unknowns", st.unknowns)?;
        d.set_item("nonzeros", st.nonzeros)?;
        Ok(d)
    }
    /// Fluid particles generated at the inflow and removed at the outflow so far.
    #[getter]
    fn open_boundary_counts(&self) -> (u64, u64) {
        with_sim!(&self.engine, s, s.open_boundary_counts())
    }
    /// Fluid particles that left the domain and were removed so far (``lost_particles='remove'``).
    #[getter]
    fn lost(&self) -> u64 {
        with_sim!(&self.engine, s, s.lost())
    }
    /// The water volume of the removed particles, one cell l0^dim each [m³; m² in 2-D].
    #[getter]
    fn lost_volume(&self) -> f64 {
        with_sim!(&self.engine, s, s.lost_volume())
    }
    /// Fluid particles absorbed by an inflow buffer (reverse flow) so far.
    #[getter]
    fn absorbed_at_inflow(&self) -> u64 {
        with_sim!(&self.engine, s, s.absorbed_at_inflow())
    }
    /// Seconds spent in each phase since the start.
    #[getter]
    fn phase_times<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let (t, extra, searches, cg, par) = with_sim!(
            &self.engine,
            s,
            (s.phase_times(), s.extra_neighbor_searches(), s.neighbor_searches(), s.cg_iterations(), s.parallel_steps())
        );
        let d = PyDict::new(py);
        d.set_item("neighbors", t.neighbors.as_secs_f64())?;
        d.set_item("explicit", t.explicit.as_secs_f64())?;
        d.set_item("assembly", t.assembly.as_secs_f64())?;
        d.set_item("solve", t.solve.as_secs_f64())?;
        d.set_item("correction", t.correction.as_secs_f64())?;
        d.set_item("extra_neighbor_searches", extra)?;
        d.set_item("neighbor_searches", searches)?;
        d.set_item("cg_iterations", cg)?;
        d.set_item("parallel_steps", par)?;
        Ok(d)
    }
    /// Seconds spent in each optional effect since the start (zero for effects that do not run).
    #[getter]
    fn effect_times<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let t = with_sim!(&self.engine, s, s.effect_times());
        let d = PyDict::new(py);
        d.set_item("viscosity", t.viscosity.as_secs_f64())?;
        d.set_item("porous_resistance", t.porous.as_secs_f64())?;
        d.set_item("collision", t.collision.as_secs_f64())?;
        d.set_item("shifting", t.shifting.as_secs_f64())?;
        d.set_item("open_boundaries", t.open_boundaries.as_secs_f64())?;
        Ok(d)
    }

    /// Binned velocity profile across the section x[axis] = position: (coordinate, velocity, count).
    #[pyo3(signature = (position, axis, width, across, bin))]
    fn velocity_profile<'py>(
        &self,
        py: Python<'py>,
        position: f64,
        axis: usize,
        width: f64,
        across: usize,
        bin: f64,
    ) -> PyResult<Profile<'py>> {
        let prof = with_sim!(&self.engine, s, probes::velocity_profile(&s.particles, axis, position, width, across, bin))
            .map_err(|e| to_py(py, e))?;
        Ok((
            prof.iter().map(|r| r.0).collect::<Vec<_>>().into_pyarray(py),
            prof.iter().map(|r| r.1).collect::<Vec<_>>().into_pyarray(py),
            prof.iter().map(|r| r.2 as u64).collect::<Vec<_>>().into_pyarray(py),
        ))
    }

    /// Mean velocity component along `axis` of the fluid within width/2 of the section (None if empty).
    fn mean_velocity(&self, py: Python<'_>, position: f64, axis: usize, width: f64) -> PyResult<Option<f64>> {
        with_sim!(&self.engine, s, probes::mean_velocity(&s.particles, axis, position, width)).map_err(|e| to_py(py, e))
    }

    /// Largest coordinate along `axis` of the fluid particles.
    fn surge_front(&self, py: Python<'_>, axis: usize) -> PyResult<Option<f64>> {
        with_sim!(&self.engine, s, probes::surge_front(&s.particles, axis)).map_err(|e| to_py(py, e))
    }

    /// The state that carries over between steps (for checkpoints), as a dict of numpy arrays and
    /// numbers; `restore` puts it back.
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        with_sim!(&self.engine, s, state_dict(py, &s.state()))
    }

    /// Puts back a state from `state()` of a simulation of the same scene and parameters.
    fn restore(&mut self, py: Python<'_>, state: &Bound<'_, PyDict>) -> PyResult<()> {
        with_sim!(&mut self.engine, s, {
            let st = state_from_dict::<D>(state)?;
            s.restore(st).map_err(|e| to_py(py, e))
        })
    }
}

fn state_dict<'py, const D: usize>(py: Python<'py>, st: &State<D>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("time", st.time)?;
    d.set_item("steps", st.steps)?;
    d.set_item("positions", to_array2(py, &st.position))?;
    d.set_item("velocities", to_array2(py, &st.velocity))?;
    d.set_item("pressure", st.pressure.clone().into_pyarray(py))?;
    d.set_item("kinds", st.kind.iter().map(|&k| k as u8).collect::<Vec<u8>>().into_pyarray(py))?;
    d.set_item("medium", st.medium.clone().into_pyarray(py))?;
    d.set_item("generated", st.generated)?;
    d.set_item("removed", st.removed)?;
    d.set_item("absorbed", st.absorbed)?;
    d.set_item("lost", st.lost)?;
    d.set_item("neighbor_positions", to_array2(py, &st.neighbor_positions))?;
    d.set_item("number_density", st.number_density.clone().into_pyarray(py))?;
    d.set_item("on_surface", st.on_surface.clone().into_pyarray(py))?;
    d.set_item("porosity", st.porosity.clone().into_pyarray(py))?;
    let solve = &st.last_solve;
    d.set_item("solve_counts", vec![solve.unknowns as u64, solve.nonzeros as u64, solve.iterations as u64].into_pyarray(py))?;
    d.set_item("solve_residual", solve.relative_residual)?;
    d.set_item("cg_iterations", st.cg_iterations)?;
    d.set_item("extra_neighbor_searches", st.extra_neighbor_searches)?;
    d.set_item("neighbor_searches", st.neighbor_searches)?;
    if let Some(k) = &st.factor {
        let f = &k.factor;
        d.set_item("factor_inv_diag", f.inv_diag.clone().into_pyarray(py))?;
        d.set_item("factor_lower_ptr", f.lower_ptr.clone().into_pyarray(py))?;
        d.set_item("factor_lower_idx", f.lower_idx.clone().into_pyarray(py))?;
        d.set_item("factor_lower_val", f.lower_val.clone().into_pyarray(py))?;
        d.set_item("factor_upper_ptr", f.upper_ptr.clone().into_pyarray(py))?;
        d.set_item("factor_upper_idx", f.upper_idx.clone().into_pyarray(py))?;
        d.set_item("factor_upper_val", f.upper_val.clone().into_pyarray(py))?;
        d.set_item("factor_rows", k.particle_of.clone().into_pyarray(py))?;
        d.set_item("factor_counts", vec![f.nnz, k.solves, k.first_iterations, k.couplings].into_pyarray(py))?;
        d.set_item("factor_omega", vec![k.omega].into_pyarray(py))?;
    }
    Ok(d)
}

/// Entry `key` of a state dict as a `T`; an error naming the key and `what` it should be.
fn item<'py, T: for<'a> FromPyObjectOwned<'py>>(d: &Bound<'py, PyDict>, key: &str, what: &str) -> PyResult<T> {
    let v = d.get_item(key)?.ok_or_else(|| invalid("state", format!("no '{key}'"), &format!("a state dict with '{key}' ({what})")))?;
    v.extract::<T>().map_err(|_| invalid(&format!("state {key}"), format!("a {}", v.get_type()), what))
}

fn state_from_dict<const D: usize>(d: &Bound<'_, PyDict>) -> PyResult<State<D>> {
    let positions = |key: &str| -> PyResult<Vec<SVector<f64, D>>> {
        let a: PyReadonlyArray2<'_, f64> = item(d, key, &format!("a float64 array of shape (N, {D})"))?;
        vectors::<D>(&format!("state {key}"), &a, None)
    };
    let codes: PyReadonlyArray1<'_, u8> = item(d, "kinds", "a uint8 array")?;
    let kind = codes
        .as_array()
        .iter()
        .enumerate()
        .map(|(i, &k)| {
            Kind::from_code(k).ok_or_else(|| invalid(&format!("state kinds[{i}]"), k, "0 (fluid), 1 (wall), 2 (dummy) or 3 (inflow)"))
        })
        .collect::<PyResult<Vec<_>>>()?;
    let floats =
        |key: &str| -> PyResult<Vec<f64>> { Ok(item::<PyReadonlyArray1<'_, f64>>(d, key, "a float64 array")?.as_array().to_vec()) };
    let counts: Vec<u64> = item::<PyReadonlyArray1<'_, u64>>(d, "solve_counts", "a uint64 array of 3")?.as_array().to_vec();
    if counts.len() != 3 {
        return Err(invalid("state solve_counts", format!("{} values", counts.len()), "unknowns, nonzeros, iterations"));
    }
    Ok(State {
        time: item(d, "time", "a float")?,
        steps: item(d, "steps", "an integer ≥ 0")?,
        position: positions("positions")?,
        velocity: positions("velocities")?,
        pressure: floats("pressure")?,
        kind,
        medium: item::<PyReadonlyArray1<'_, u16>>(d, "medium", "a uint16 array")?.as_array().to_vec(),
        generated: item(d, "generated", "an integer ≥ 0")?,
        removed: item(d, "removed", "an integer ≥ 0")?,
        absorbed: item(d, "absorbed", "an integer ≥ 0")?,
        // absent from the states written before lost water was counted
        lost: if d.contains("lost")? { item(d, "lost", "an integer ≥ 0")? } else { 0 },
        neighbor_positions: positions("neighbor_positions")?,
        number_density: floats("number_density")?,
        on_surface: item::<PyReadonlyArray1<'_, bool>>(d, "on_surface", "a bool array")?.as_array().to_vec(),
        porosity: floats("porosity")?,
        last_solve: SolveStats {
            unknowns: counts[0] as usize,
            nonzeros: counts[1] as usize,
            iterations: counts[2] as usize,
            relative_residual: item(d, "solve_residual", "a float")?,
        },
        cg_iterations: item(d, "cg_iterations", "an integer ≥ 0")?,
        extra_neighbor_searches: item(d, "extra_neighbor_searches", "an integer ≥ 0")?,
        neighbor_searches: item(d, "neighbor_searches", "an integer ≥ 0")?,
        factor: kept_factor(d)?,
    })
}

/// The kept factor of a state dict (`factor_*` entries; none in states without one).
fn kept_factor(d: &Bound<'_, PyDict>) -> PyResult<Option<KeptFactorState>> {
    if !d.contains("factor_rows")? {
        return Ok(None);
    }
    fn array<T: numpy::Element + Clone + 'static>(d: &Bound<'_, PyDict>, key: &str, what: &str) -> PyResult<Vec<T>> {
        Ok(item::<PyReadonlyArray1<'_, T>>(d, key, what)?.as_array().to_vec())
    }
    let counts: Vec<u64> = array(d, "factor_counts", "a uint64 array of 4")?;
    let omega: Vec<f64> = array(d, "factor_omega", "a float64 array of 1")?;
    if counts.len() != 4 || omega.len() != 1 {
        return Err(invalid("state factor_counts", format!("{} values", counts.len()), "nnz, solves, first iterations, couplings"));
    }
    Ok(Some(KeptFactorState {
        factor: FactorArrays {
            inv_diag: array(d, "factor_inv_diag", "a float64 array")?,
            lower_ptr: array(d, "factor_lower_ptr", "a uint64 array")?,
            lower_idx: array(d, "factor_lower_idx", "a uint32 array")?,
            lower_val: array(d, "factor_lower_val", "a float32 array")?,
            upper_ptr: array(d, "factor_upper_ptr", "a uint64 array")?,
            upper_idx: array(d, "factor_upper_idx", "a uint32 array")?,
            upper_val: array(d, "factor_upper_val", "a float32 array")?,
            nnz: counts[0],
        },
        particle_of: array(d, "factor_rows", "a uint32 array")?,
        solves: counts[1],
        first_iterations: counts[2],
        omega: omega[0],
        couplings: counts[3],
    }))
}

/// The particles of a scene description: a dict of `positions` (N, dim), `kinds` (N,),
/// `domain_lo`, `domain_hi`, `solids` (M, 2 dim) and `lattice` (the hexagonal packing's spacings
/// (a, b), the face-centred cubic packing's nearest-neighbour distance (a,), or None).
#[pyfunction]
fn build_scene<'py>(py: Python<'py>, scene: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
    fn arrays<'py, const D: usize>(py: Python<'py>, scene: &Scene<D>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("positions", to_array2(py, &scene.particles.position))?;
        d.set_item("kinds", scene.particles.kind.iter().map(|&k| k as u8).collect::<Vec<u8>>().into_pyarray(py))?;
        d.set_item("domain_lo", scene.domain.bounds.lo.as_slice().to_vec().into_pyarray(py))?;
        d.set_item("domain_hi", scene.domain.bounds.hi.as_slice().to_vec().into_pyarray(py))?;
        let solids: Vec<f64> = scene.solids.iter().flat_map(|s| s.lo.iter().chain(s.hi.iter()).copied().collect::<Vec<_>>()).collect();
        d.set_item("solids", Array2::from_shape_vec((scene.solids.len(), 2 * D), solids).expect("shape").into_pyarray(py))?;
        match scene.packing {
            Packing::Square => d.set_item("lattice", py.None())?,
            Packing::Hexagonal { a, b } => d.set_item("lattice", (a, b))?,
            Packing::FaceCentredCubic { a } => d.set_item("lattice", (a,))?,
        }
        Ok(d)
    }
    let description = scene_description(scene)?;
    match description.dim {
        2 => arrays::<2>(py, &description.build::<2>().map_err(|e| to_py(py, e))?),
        3 => arrays::<3>(py, &description.build::<3>().map_err(|e| to_py(py, e))?),
        other => Err(invalid("dim", other, "2 or 3")),
    }
}

#[pymodule]
mod _core {
    #[pymodule_export]
    use super::Simulation;
    #[pymodule_export]
    use super::build_scene;
    #[pymodule_export]
    use super::errors::UnstableCause;
    #[pymodule_export]
    use super::{option_schema, resolve_parameters};

    /// The exception classes (`MpsError`, `InvalidParameterError`, `UnstableError`, `CheckpointError`).
    #[pymodule_init]
    fn init(m: &pyo3::Bound<'_, pyo3::types::PyModule>) -> pyo3::PyResult<()> {
        super::errors::add_to(m)
    }
}
