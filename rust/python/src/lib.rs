//! Python binding of mpsflow-core: converts and validates, nothing else. The physics is in the core.

use mpsflow_core::boundaries::open::{Inflow, InflowBuffer, Outflow, Reservoir};
use mpsflow_core::effects::collision::Collision;
use mpsflow_core::effects::porous::{Medium, PorousZone, Resistance, ZoneShape};
use mpsflow_core::kernel::Packing;
use mpsflow_core::operators::GradientReference;
use mpsflow_core::pressure::solver::{CgKernel, DEFAULT_TWO_LEVEL_UNKNOWNS, Preconditioner, SolveStats};
use mpsflow_core::pressure::{ConstraintWeight, DEFAULT_LAPLACIAN_BLEND, PorousPressure, PressureModel, SourceTerm};
use mpsflow_core::scene::SceneBuilder;
use mpsflow_core::simulation::State;
use mpsflow_core::{Aabb, Domain, Kind, MpsError, Parameters, Particles, Scene, probes};
use nalgebra::SVector;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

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

fn vector<const D: usize>(name: &str, v: &[f64]) -> PyResult<SVector<f64, D>> {
    if v.len() != D {
        return Err(invalid(name, format!("{v:?}"), &format!("{D} components")));
    }
    Ok(SVector::from_iterator(v.iter().copied()))
}

fn to_array2<'py, const D: usize>(py: Python<'py>, v: &[SVector<f64, D>]) -> Bound<'py, PyArray2<f64>> {
    let flat: Vec<f64> = v.iter().flat_map(|x| x.iter().copied()).collect();
    Array2::from_shape_vec((v.len(), D), flat).expect("shape").into_pyarray(py)
}

/// Options accepted by `Simulation(**options)`, with the parameter each sets.
const OPTIONS: &[&str] = &[
    "formulation",
    "density",
    "viscosity",
    "gravity",
    "body_force",
    "number_density_radius",
    "laplacian_radius",
    "surface_threshold",
    "relaxation",
    "compressibility",
    "source_term",
    "mixed_source_weight",
    "clip_negative_pressure",
    "gradient",
    "gradient_correction",
    "pressure_model",
    "laplacian_blend",
    "constraint_weight",
    "collision",
    "shifting",
    "collision_distance",
    "wall_collision_distance",
    "restitution",
    "preconditioner",
    "mic_omega",
    "cg_tolerance",
    "cg_max_iterations",
    "cg_kernel",
    "resistance",
    "porosity_smoothing",
    "porous_pressure",
    "resistance_gravity",
    "speed_limit",
    "max_courant",
    "neighbor_skin",
    "courant",
    "threads",
    "parallel_threshold",
];

fn parameters<const D: usize>(dt: f64, options: Option<&Bound<'_, PyDict>>) -> PyResult<Parameters<D>> {
    let get = |key: &str| -> Option<Bound<'_, PyAny>> { options.and_then(|o| o.get_item(key).ok().flatten()) };
    if let Some(o) = options {
        for key in o.keys() {
            let key: String = key.extract()?;
            if !OPTIONS.contains(&key.as_str()) {
                return Err(invalid("option", &key, &format!("one of {}", OPTIONS.join(", "))));
            }
        }
    }
    // an option that must be a string (one of a few names)
    let text = |key: &str| -> PyResult<Option<String>> {
        get(key)
            .map(|v| {
                v.extract::<String>()
                    .map_err(|_| invalid(key, v.to_string(), "a string (one of the names listed in help(mpsflow.Simulation))"))
            })
            .transpose()
    };
    let mut p = match text("formulation")?.as_deref() {
        None | Some("standard") => Parameters::<D>::standard(dt),
        Some("paper") => Parameters::<D>::paper(dt),
        Some("mps_basic") => Parameters::<D>::mps_basic(dt),
        Some(other) => return Err(invalid("formulation", other, "'standard', 'mps_basic' or 'paper'")),
    };
    macro_rules! set {
        ($key:literal, $t:ty, $field:expr) => {
            if let Some(v) = get($key) {
                $field = v.extract::<$t>().map_err(|_| invalid($key, v.to_string(), concat!("a value of type ", stringify!($t))))?;
            }
        };
    }
    set!("density", f64, p.density);
    set!("viscosity", f64, p.viscosity);
    if let Some(v) = get("gravity") {
        p.gravity = vector("gravity", &v.extract::<Vec<f64>>().map_err(|_| invalid("gravity", v.to_string(), "a vector of floats"))?)?;
    }
    if let Some(v) = get("body_force") {
        p.body_force =
            vector("body_force", &v.extract::<Vec<f64>>().map_err(|_| invalid("body_force", v.to_string(), "a vector of floats"))?)?;
    }
    set!("number_density_radius", f64, p.number_density_radius);
    set!("laplacian_radius", f64, p.laplacian_radius);
    set!("surface_threshold", f64, p.surface_threshold);
    set!("relaxation", f64, p.relaxation);
    set!("compressibility", f64, p.compressibility);
    set!("clip_negative_pressure", bool, p.clip_negative_pressure);
    let mut weight = 0.01;
    set!("mixed_source_weight", f64, weight);
    match text("source_term")?.as_deref() {
        None => {}
        Some("number_density") => p.source_term = SourceTerm::NumberDensity,
        Some("mixed") => p.source_term = SourceTerm::Mixed { weight },
        Some(other) => return Err(invalid("source_term", other, "'number_density' (paper) or 'mixed' (Tanaka & Masunaga 2010)")),
    }
    match text("gradient")?.as_deref() {
        None => {}
        Some("own") => p.gradient = GradientReference::Own,
        Some("min") => p.gradient = GradientReference::NeighborMinimum,
        Some(other) => return Err(invalid("gradient", other, "'own' (paper) or 'min' (Koshizuka & Oka 1996)")),
    }
    set!("gradient_correction", bool, p.gradient_correction);
    match text("pressure_model")?.as_deref() {
        None => {}
        Some("laplacian") => p.pressure_model = PressureModel::Laplacian,
        Some("constraint") => p.use_constraint_pressure(DEFAULT_LAPLACIAN_BLEND),
        Some(other) => {
            return Err(invalid(
                "pressure_model",
                other,
                "'laplacian' (the paper's eqs. 5 and 12) or 'constraint' (the number-density constraint's projection)",
            ));
        }
    }
    match text("constraint_weight")?.as_deref() {
        None => {}
        Some(name @ ("mps" | "smooth")) => match &mut p.pressure_model {
            PressureModel::Constraint { weight, .. } => {
                *weight = if name == "smooth" { ConstraintWeight::Smooth } else { ConstraintWeight::Mps }
            }
            PressureModel::Laplacian => return Err(invalid("constraint_weight", name, "only with pressure_model='constraint'")),
        },
        Some(other) => return Err(invalid("constraint_weight", other, "'mps' (eq. 7) or 'smooth' (r_e/r + r/r_e − 2, no slope at r_e)")),
    }
    if let Some(v) = get("laplacian_blend") {
        let blend = v.extract::<f64>().map_err(|_| invalid("laplacian_blend", v.to_string(), "a value of type f64"))?;
        match &mut p.pressure_model {
            PressureModel::Constraint { laplacian_blend, .. } => *laplacian_blend = blend,
            PressureModel::Laplacian => {
                return Err(invalid(
                    "laplacian_blend",
                    v.to_string(),
                    "only with pressure_model='constraint' (the Laplacian model has no blend)",
                ));
            }
        }
    }
    let mut collision = p.collision.is_some();
    set!("collision", bool, collision);
    let mut c = p.collision.unwrap_or_default();
    set!("collision_distance", f64, c.distance_ratio);
    set!("wall_collision_distance", f64, c.wall_distance_ratio);
    set!("restitution", f64, c.restitution);
    p.collision = collision.then_some(Collision { ..c });
    match text("preconditioner")?.as_deref() {
        None => {}
        Some("auto") => {
            p.solver.preconditioner = Preconditioner::ModifiedIncompleteCholesky { omega: 0.97 };
            p.solver.two_level_above = Some(DEFAULT_TWO_LEVEL_UNKNOWNS);
        }
        Some("mic0") => {
            p.solver.preconditioner = Preconditioner::ModifiedIncompleteCholesky { omega: 0.97 };
            p.solver.two_level_above = None;
        }
        Some("ic0") => p.solver.preconditioner = Preconditioner::IncompleteCholesky,
        Some("jacobi") => p.solver.preconditioner = Preconditioner::Jacobi,
        Some("two_level") => p.solver.preconditioner = Preconditioner::TwoLevel,
        Some(other) => {
            return Err(invalid(
                "preconditioner",
                other,
                &format!(
                    "'auto' (default: 'mic0', and 'two_level' from {DEFAULT_TWO_LEVEL_UNKNOWNS} unknowns in 2-D), 'mic0', 'two_level' (IC(0) with aggregate deflation), 'ic0' (the paper's ICCG) or 'jacobi'"
                ),
            ));
        }
    }
    if let Some(v) = get("mic_omega") {
        let omega = v.extract::<f64>().map_err(|_| invalid("mic_omega", v.to_string(), "a float"))?;
        if !(0.0..=1.0).contains(&omega) {
            return Err(invalid("mic_omega", omega, "a relaxation ω in [0, 1]"));
        }
        p.solver.preconditioner = Preconditioner::ModifiedIncompleteCholesky { omega };
    }
    set!("shifting", f64, p.shifting);
    match text("resistance")?.as_deref() {
        None => {}
        Some("explicit") => p.resistance = Resistance::Explicit,
        Some("semi_implicit") => p.resistance = Resistance::SemiImplicit,
        Some(other) => return Err(invalid("resistance", other, "'semi_implicit' (default) or 'explicit' (the paper's eq. 10)")),
    }
    set!("porosity_smoothing", bool, p.porosity_smoothing);
    match text("porous_pressure")?.as_deref() {
        None => {}
        Some("local") => p.porous_pressure = PorousPressure::LocalSource,
        Some("harmonic") => p.porous_pressure = PorousPressure::HarmonicMean,
        Some(other) => {
            return Err(invalid(
                "porous_pressure",
                other,
                "'local' (the paper's eq. 12) or 'harmonic' (divergence form, harmonic mean per pair)",
            ));
        }
    }
    set!("resistance_gravity", f64, p.resistance_gravity);
    set!("cg_tolerance", f64, p.solver.rel_tolerance);
    set!("cg_max_iterations", usize, p.solver.max_iterations);
    match text("cg_kernel")?.as_deref() {
        None => {}
        Some("fused") => p.solver.kernel = CgKernel::Fused,
        Some("faer") => p.solver.kernel = CgKernel::Faer,
        Some(other) => return Err(invalid("cg_kernel", other, "'fused' (default) or 'faer' (faer's conjugate_gradient)")),
    }
    set!("speed_limit", f64, p.health.speed_limit);
    set!("max_courant", f64, p.health.max_courant);
    set!("neighbor_skin", f64, p.neighbor_skin);
    set!("threads", usize, p.threads);
    set!("parallel_threshold", usize, p.parallel_threshold);
    set!("courant", f64, p.courant);
    Ok(p)
}

fn parameters_dict<'py, const D: usize>(py: Python<'py>, p: &Parameters<D>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("dt", p.dt)?;
    d.set_item("density", p.density)?;
    d.set_item("viscosity", p.viscosity)?;
    d.set_item("gravity", p.gravity.as_slice().to_vec())?;
    d.set_item("body_force", p.body_force.as_slice().to_vec())?;
    d.set_item("number_density_radius", p.number_density_radius)?;
    d.set_item("laplacian_radius", p.laplacian_radius)?;
    d.set_item("surface_threshold", p.surface_threshold)?;
    d.set_item("relaxation", p.relaxation)?;
    d.set_item("compressibility", p.compressibility)?;
    match p.source_term {
        SourceTerm::NumberDensity => d.set_item("source_term", "number_density")?,
        SourceTerm::Mixed { weight } => {
            d.set_item("source_term", "mixed")?;
            d.set_item("mixed_source_weight", weight)?;
        }
    }
    d.set_item("clip_negative_pressure", p.clip_negative_pressure)?;
    d.set_item("gradient", if p.gradient == GradientReference::Own { "own" } else { "min" })?;
    d.set_item("gradient_correction", p.gradient_correction)?;
    match p.pressure_model {
        PressureModel::Laplacian => d.set_item("pressure_model", "laplacian")?,
        PressureModel::Constraint { laplacian_blend, weight } => {
            d.set_item("pressure_model", "constraint")?;
            d.set_item("laplacian_blend", laplacian_blend)?;
            d.set_item("constraint_weight", if weight == ConstraintWeight::Smooth { "smooth" } else { "mps" })?;
        }
    }
    d.set_item("collision", p.collision.is_some())?;
    if let Some(c) = p.collision {
        d.set_item("collision_distance", c.distance_ratio)?;
        d.set_item("wall_collision_distance", c.wall_distance_ratio)?;
        d.set_item("restitution", c.restitution)?;
    }
    d.set_item("shifting", p.shifting)?;
    match p.solver.preconditioner {
        Preconditioner::Jacobi => d.set_item("preconditioner", "jacobi")?,
        Preconditioner::IncompleteCholesky => d.set_item("preconditioner", "ic0")?,
        Preconditioner::ModifiedIncompleteCholesky { omega } => {
            d.set_item("preconditioner", if p.solver.two_level_above.is_some() { "auto" } else { "mic0" })?;
            d.set_item("mic_omega", omega)?;
        }
        Preconditioner::TwoLevel => d.set_item("preconditioner", "two_level")?,
    }
    d.set_item("cg_tolerance", p.solver.rel_tolerance)?;
    d.set_item("cg_max_iterations", p.solver.max_iterations)?;
    d.set_item("cg_kernel", if p.solver.kernel == CgKernel::Faer { "faer" } else { "fused" })?;
    d.set_item("resistance", if p.resistance == Resistance::Explicit { "explicit" } else { "semi_implicit" })?;
    d.set_item("porosity_smoothing", p.porosity_smoothing)?;
    d.set_item("porous_pressure", if p.porous_pressure == PorousPressure::HarmonicMean { "harmonic" } else { "local" })?;
    d.set_item("resistance_gravity", p.resistance_gravity)?;
    d.set_item("speed_limit", p.health.speed_limit)?;
    d.set_item("max_courant", p.health.max_courant)?;
    d.set_item("neighbor_skin", p.neighbor_skin)?;
    d.set_item("threads", p.threads)?;
    d.set_item("parallel_threshold", p.parallel_threshold)?;
    d.set_item("courant", p.courant)?;
    Ok(d)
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

fn scene<const D: usize>(
    spacing: f64,
    positions: &PyReadonlyArray2<'_, f64>,
    kinds: &PyReadonlyArray1<'_, u8>,
    domain: (Vec<f64>, Vec<f64>),
    periodic: Vec<bool>,
    solids: &PyReadonlyArray2<'_, f64>,
    free_surface: bool,
    media: &[(f64, f64, f64, f64)],
    zones: &[(String, Vec<f64>, u16)],
    inflow: Option<(String, Vec<f64>)>,
    outflow: Option<(usize, f64, f64)>,
    packing: Option<(f64, f64)>,
) -> PyResult<Scene<D>> {
    let position = vectors::<D>("positions", positions, None)?;
    let n = position.len();
    let kinds = kinds.as_array();
    if kinds.len() != n {
        return Err(invalid("kinds", format!("an array of length {}", kinds.len()), &format!("length {n} (one per particle)")));
    }
    let kind = kinds
        .iter()
        .enumerate()
        .map(|(i, &k)| Kind::from_code(k).ok_or_else(|| invalid(&format!("kinds[{i}]"), k, "0 (fluid), 1 (wall), 2 (dummy) or 3 (inflow)")))
        .collect::<PyResult<Vec<_>>>()?;
    if periodic.len() != D {
        return Err(invalid("periodic", format!("{periodic:?}"), &format!("{D} flags")));
    }
    let solid_rows = solids.shape()[0];
    if solids.shape()[1] != 2 * D {
        return Err(invalid("solids", format!("an array of shape {:?}", solids.shape()), &format!("shape (M, {}) : lo then hi", 2 * D)));
    }
    let s = solids.as_array();
    let solids = (0..solid_rows)
        .map(|r| {
            let row: Vec<f64> = s.row(r).iter().copied().collect();
            Aabb::new(SVector::from_column_slice(&row[..D]), SVector::from_column_slice(&row[D..]))
        })
        .collect();
    let mut flags = [false; D];
    flags.copy_from_slice(&periodic);
    let particles = Particles { velocity: vec![SVector::zeros(); n], pressure: vec![0.0; n], medium: vec![0; n], position, kind };
    let mut all_media = vec![Medium::FREE_WATER];
    all_media.extend(media.iter().map(|&(porosity, a, b, gamma)| Medium { porosity, a, b, gamma }));
    let zones = zones
        .iter()
        .enumerate()
        .map(|(k, (what, coords, medium))| {
            let shape = match what.as_str() {
                "box" if coords.len() == 2 * D => {
                    ZoneShape::Box(Aabb::new(SVector::from_column_slice(&coords[..D]), SVector::from_column_slice(&coords[D..])))
                }
                "polygon" if coords.len() % 2 == 0 => ZoneShape::Polygon(coords.chunks(2).map(|c| [c[0], c[1]]).collect()),
                _ => {
                    return Err(invalid(
                        &format!("zones[{k}]"),
                        format!("{what} with {} coordinates", coords.len()),
                        "a box (lo then hi) or a 2-D polygon (x, y pairs)",
                    ));
                }
            };
            Ok(PorousZone { shape, medium: *medium })
        })
        .collect::<PyResult<Vec<_>>>()?;
    Ok(Scene {
        spacing,
        packing: packing.map_or(Packing::Square, |(a, b)| Packing::Hexagonal { a, b }),
        particles,
        domain: Domain::new(Aabb::new(vector("domain_lo", &domain.0)?, vector("domain_hi", &domain.1)?), flags),
        solids,
        free_surface,
        media: all_media,
        zones,
        inflow: match inflow {
            None => None,
            // reservoir: lo, hi, level
            Some((kind, v)) if kind == "reservoir" && v.len() == 2 * D + 1 => Some(Inflow::Reservoir(Reservoir {
                region: Aabb::new(vector("reservoir lo", &v[..D])?, vector("reservoir hi", &v[D..2 * D])?),
                level: v[2 * D],
            })),
            // buffer: axis, face, side, length, level, speed (NaN: extrapolated)
            Some((kind, v)) if kind == "buffer" && v.len() == 6 => {
                if !(v[0] >= 0.0 && v[0].fract() == 0.0 && v[0] < (D - 1) as f64) {
                    return Err(invalid("inflow axis", v[0], &format!("a horizontal axis index below {}", D - 1)));
                }
                Some(Inflow::Buffer(InflowBuffer {
                    axis: v[0] as usize,
                    face: v[1],
                    side: v[2],
                    length: v[3],
                    level: v[4],
                    speed: (!v[5].is_nan()).then_some(v[5]),
                }))
            }
            Some((kind, v)) => {
                return Err(invalid(
                    "inflow",
                    format!("{kind} with {} numbers", v.len()),
                    &format!("('reservoir', lo + hi + [level]) or ('buffer', [axis, face, side, length, level, speed])"),
                ));
            }
        },
        outflow: outflow.map(|(axis, position, side)| Outflow { axis, position, side }),
    })
}

/// The engine: a simulation of one scene with fixed parameters.
#[pyclass(module = "mpsflow._core")]
struct Simulation {
    engine: Engine,
}

#[pymethods]
impl Simulation {
    #[new]
    #[pyo3(signature = (dim, spacing, positions, kinds, domain_lo, domain_hi, periodic, solids, free_surface, dt, media=Vec::new(), zones=Vec::new(), inflow=None, outflow=None, packing=None, **options))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        dim: usize,
        spacing: f64,
        positions: PyReadonlyArray2<'_, f64>,
        kinds: PyReadonlyArray1<'_, u8>,
        domain_lo: Vec<f64>,
        domain_hi: Vec<f64>,
        periodic: Vec<bool>,
        solids: PyReadonlyArray2<'_, f64>,
        free_surface: bool,
        dt: f64,
        media: Vec<(f64, f64, f64, f64)>,
        zones: Vec<(String, Vec<f64>, u16)>,
        inflow: Option<(String, Vec<f64>)>,
        outflow: Option<(usize, f64, f64)>,
        packing: Option<(f64, f64)>,
        options: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let engine = match dim {
            2 => Engine::D2(
                mpsflow_core::Simulation::new(
                    scene::<2>(
                        spacing,
                        &positions,
                        &kinds,
                        (domain_lo, domain_hi),
                        periodic,
                        &solids,
                        free_surface,
                        &media,
                        &zones,
                        inflow,
                        outflow,
                        packing,
                    )?,
                    parameters::<2>(dt, options)?,
                )
                .map_err(|e| to_py(py, e))?,
            ),
            3 => Engine::D3(
                mpsflow_core::Simulation::new(
                    scene::<3>(
                        spacing,
                        &positions,
                        &kinds,
                        (domain_lo, domain_hi),
                        periodic,
                        &solids,
                        free_surface,
                        &media,
                        &zones,
                        inflow,
                        outflow,
                        packing,
                    )?,
                    parameters::<3>(dt, options)?,
                )
                .map_err(|e| to_py(py, e))?,
            ),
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
        with_sim!(&self.engine, s, s.parameters().dt)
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
    /// Fluid particles absorbed by an inflow buffer (reverse flow) so far.
    #[getter]
    fn absorbed_at_inflow(&self) -> u64 {
        with_sim!(&self.engine, s, s.absorbed_at_inflow())
    }
    /// Seconds spent in each phase since the start.
    #[getter]
    fn phase_times<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let (t, extra, cg, par) =
            with_sim!(&self.engine, s, (s.phase_times(), s.extra_neighbor_searches(), s.cg_iterations(), s.parallel_steps()));
        let d = PyDict::new(py);
        d.set_item("neighbors", t.neighbors.as_secs_f64())?;
        d.set_item("explicit", t.explicit.as_secs_f64())?;
        d.set_item("assembly", t.assembly.as_secs_f64())?;
        d.set_item("solve", t.solve.as_secs_f64())?;
        d.set_item("correction", t.correction.as_secs_f64())?;
        d.set_item("extra_neighbor_searches", extra)?;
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
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<u64>>)> {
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
    d.set_item("neighbor_positions", to_array2(py, &st.neighbor_positions))?;
    d.set_item("number_density", st.number_density.clone().into_pyarray(py))?;
    d.set_item("on_surface", st.on_surface.clone().into_pyarray(py))?;
    d.set_item("porosity", st.porosity.clone().into_pyarray(py))?;
    let solve = &st.last_solve;
    d.set_item("solve_counts", vec![solve.unknowns as u64, solve.nonzeros as u64, solve.iterations as u64].into_pyarray(py))?;
    d.set_item("solve_residual", solve.relative_residual)?;
    d.set_item("cg_iterations", st.cg_iterations)?;
    d.set_item("extra_neighbor_searches", st.extra_neighbor_searches)?;
    Ok(d)
}

fn state_from_dict<const D: usize>(d: &Bound<'_, PyDict>) -> PyResult<State<D>> {
    fn item<'py, T: for<'a> FromPyObjectOwned<'py>>(d: &Bound<'py, PyDict>, key: &str, what: &str) -> PyResult<T> {
        let v = d.get_item(key)?.ok_or_else(|| invalid("state", format!("no '{key}'"), &format!("a state dict with '{key}' ({what})")))?;
        v.extract::<T>().map_err(|_| invalid(&format!("state {key}"), format!("a {}", v.get_type()), what))
    }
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
    })
}

/// The most particles a scene may have (what `build_particles` makes).
const MAX_PARTICLES: usize = 20_000_000;

/// Builds the particles of a scene from shapes: `shapes` is a list of (what, lo, hi) with what in
/// "water", "solid", "tank", "open_tank". Returns (positions, kinds, domain_lo, domain_hi, solids).
#[pyfunction]
#[pyo3(signature = (dim, spacing, layers, shapes, periodic, domain=None, packing="square"))]
#[allow(clippy::type_complexity)]
fn build_particles<'py>(
    py: Python<'py>,
    dim: usize,
    spacing: f64,
    layers: usize,
    shapes: &Bound<'py, PyList>,
    periodic: Vec<Option<(f64, f64)>>,
    domain: Option<(Vec<f64>, Vec<f64>)>,
    packing: &str,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<u8>>, Vec<f64>, Vec<f64>, Bound<'py, PyArray2<f64>>, Option<(f64, f64)>)> {
    #[allow(clippy::type_complexity)]
    fn build<'py, const D: usize>(
        py: Python<'py>,
        spacing: f64,
        layers: usize,
        shapes: &Bound<'py, PyList>,
        periodic: Vec<Option<(f64, f64)>>,
        domain: Option<(Vec<f64>, Vec<f64>)>,
        hexagonal: bool,
    ) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<u8>>, Vec<f64>, Vec<f64>, Bound<'py, PyArray2<f64>>, Option<(f64, f64)>)>
    {
        let mut b = SceneBuilder::<D>::new(spacing, layers);
        if periodic.len() != D {
            return Err(invalid("periodic", format!("{periodic:?}"), &format!("{D} entries")));
        }
        for (k, p) in periodic.iter().enumerate() {
            if let Some((lo, hi)) = p {
                b.periodic(k, *lo, *hi);
            }
        }
        if hexagonal {
            b.hexagonal_packing();
        }
        if let Some((lo, hi)) = domain {
            b.domain(Aabb::new(vector("domain lo", &lo)?, vector("domain hi", &hi)?));
        }
        let mut total = 0.0;
        for item in shapes.iter() {
            let (what, lo, hi): (String, Vec<f64>, Vec<f64>) = item
                .extract()
                .map_err(|_| invalid("shape", item.to_string(), "a tuple (what, lo, hi) of a name and two coordinate lists"))?;
            let bx = Aabb::new(vector("box lo", &lo)?, vector("box hi", &hi)?);
            // count the lattice points before making them: a huge box must not exhaust memory
            let margin = if what.contains("tank") { 2.0 * layers as f64 * spacing } else { 0.0 };
            total += (0..D).map(|k| ((bx.hi[k] - bx.lo[k] + margin) / spacing).ceil().max(0.0)).product::<f64>();
            if total.is_nan() || total > MAX_PARTICLES as f64 {
                return Err(invalid(
                    "scene",
                    format!("about {total:.3e} particles"),
                    &format!("at most {MAX_PARTICLES} particles: smaller boxes or a larger spacing"),
                ));
            }
            match what.as_str() {
                "water" => b.add_water(bx),
                "solid" => b.add_solid(bx),
                "tank" => b.add_tank(bx, false),
                "open_tank" => b.add_tank(bx, true),
                "inflow" => b.fill(bx, Kind::Inflow),
                other => return Err(invalid("shape", other, "'water', 'solid', 'tank', 'open_tank' or 'inflow'")),
            };
        }
        let scene = b.build().map_err(|e| to_py(py, e))?;
        let kinds: Vec<u8> = scene.particles.kind.iter().map(|&k| k as u8).collect();
        let solids: Vec<f64> = scene.solids.iter().flat_map(|s| s.lo.iter().chain(s.hi.iter()).copied().collect::<Vec<_>>()).collect();
        let m = scene.solids.len();
        Ok((
            to_array2(py, &scene.particles.position),
            kinds.into_pyarray(py),
            scene.domain.bounds.lo.as_slice().to_vec(),
            scene.domain.bounds.hi.as_slice().to_vec(),
            Array2::from_shape_vec((m, 2 * D), solids).expect("shape").into_pyarray(py),
            match scene.packing {
                Packing::Square => None,
                Packing::Hexagonal { a, b } => Some((a, b)),
            },
        ))
    }
    if !(spacing.is_finite() && spacing > 0.0) {
        return Err(invalid("spacing", spacing, "a finite spacing > 0 m"));
    }
    let hexagonal = match packing {
        "square" => false,
        "hexagonal" => true,
        other => return Err(invalid("packing", other, "'square' or 'hexagonal' (2-D)")),
    };
    match dim {
        2 => build::<2>(py, spacing, layers, shapes, periodic, domain, hexagonal),
        3 => build::<3>(py, spacing, layers, shapes, periodic, domain, hexagonal),
        other => Err(invalid("dim", other, "2 or 3")),
    }
}

#[pymodule]
mod _core {
    #[pymodule_export]
    use super::Simulation;
    #[pymodule_export]
    use super::build_particles;
    #[pymodule_export]
    use super::errors::{CheckpointError, PyMpsError, UnstableCause};

    /// The exception classes with two bases (`InvalidParameterError`, `UnstableError`).
    #[pymodule_init]
    fn init(m: &pyo3::Bound<'_, pyo3::types::PyModule>) -> pyo3::PyResult<()> {
        super::errors::add_to(m)
    }
}
