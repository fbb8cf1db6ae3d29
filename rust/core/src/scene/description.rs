//! The scene as plain data: what the Python `Scene` builds, what crosses into the engine and what
//! a scene file holds. Only [`SceneDescription::build`] turns it into particles (through
//! [`SceneBuilder`]), so a scene is made in one place, by the core.
//!
//! It is serde data without the dimension in its type (coordinates are lists of `dim` numbers):
//! the binding converts a Python dict into it with no knowledge of its fields, and `build` checks
//! every list's length against `dim`, naming the field.

use super::{CELL_TOLERANCE, Scene, SceneBuilder};
use crate::boundaries::open::{Inflow, InflowBuffer, Reservoir};
use crate::domain::Aabb;
use crate::effects::porous::{Medium, ZoneShape};
use crate::error::{MpsError, Result};
use crate::particles::Kind;
use nalgebra::SVector;
use serde::{Deserialize, Serialize};

/// The most particles a scene may have: shapes are counted before any particle is made, so a
/// huge box is refused instead of exhausting memory.
pub const MAX_PARTICLES: usize = 20_000_000;

/// Everything that makes a scene, in the order it is made.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneDescription {
    /// Particle spacing l0 [m].
    pub spacing: f64,
    /// 2 or 3.
    pub dim: usize,
    /// Wall layers (one pressure layer plus dummies); should cover the largest effective radius.
    #[serde(default = "default_wall_layers")]
    pub wall_layers: usize,
    /// Whether the scene has a free surface to detect (false: a closed, full duct).
    #[serde(default = "default_true")]
    pub free_surface: bool,
    /// The lattice the particles start on.
    #[serde(default)]
    pub packing: PackingName,
    /// Boxes of particles, in order.
    #[serde(default)]
    pub shapes: Vec<Shape>,
    /// Per axis: `None`, or the period `[lo, hi)` (empty: no periodic axis).
    #[serde(default)]
    pub periodic: Vec<Option<[f64; 2]>>,
    /// The domain (default: the particles' bounding box, one spacing wider, as much again above).
    #[serde(default)]
    pub domain: Option<Bounds>,
    /// Porous zones, later ones winning where they overlap.
    #[serde(default)]
    pub zones: Vec<Zone>,
    #[serde(default)]
    pub inflow: Option<InflowDescription>,
    #[serde(default)]
    pub outflow: Option<OutflowDescription>,
}

fn default_wall_layers() -> usize {
    4
}
fn default_true() -> bool {
    true
}

/// A box `[lo, hi]` (`dim` coordinates each).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bounds {
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
}

/// The lattice of a scene.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PackingName {
    /// The paper's square (cubic) lattice.
    #[default]
    Square,
    /// The hexagonal lattice (2-D), walls and water on one lattice.
    Hexagonal,
    /// The face-centred cubic lattice (3-D), walls and water on one lattice.
    Fcc,
}

/// What a shape is filled with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShapeKind {
    /// Fluid particles filling the box.
    Water,
    /// Wall particles filling the box (a solid that water cannot enter).
    Solid,
    /// A closed tank around the box (walls `wall_layers` thick outside it).
    Tank,
    /// A tank open at the top.
    OpenTank,
    /// The inflow buffer's particles (with a buffer [`InflowDescription`]).
    Inflow,
}

/// One shape of particles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shape {
    pub kind: ShapeKind,
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
}

/// A porous zone: a shape and its medium.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Zone {
    pub shape: ZoneShapeDescription,
    pub medium: MediumDescription,
}

/// The region of a porous zone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ZoneShapeDescription {
    Box {
        lo: Vec<f64>,
        hi: Vec<f64>,
    },
    /// A 2-D polygon (x, z vertices).
    Polygon {
        vertices: Vec<[f64; 2]>,
    },
}

/// A porous medium: porosity n and the Forchheimer coefficients (paper eq. 3).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MediumDescription {
    pub porosity: f64,
    /// Linear coefficient a [s/m].
    pub a: f64,
    /// Quadratic coefficient b [s²/m²].
    pub b: f64,
    /// Added-mass coefficient γ.
    pub gamma: f64,
}

/// An inflow that holds a water level.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum InflowDescription {
    /// Free water filling `[lo, hi]` up to `level`, topped up to it (add its water as a shape).
    Reservoir { lo: Vec<f64>, hi: Vec<f64>, level: f64 },
    /// Moving inflow particles (an `inflow` shape) behind the face `x[axis] = face`, on `side`
    /// (+1: at larger coordinates, the water flows towards −x), `length` thick, holding `level`;
    /// `speed`: given, or `None` to extrapolate it from the water in front.
    Buffer { axis: usize, face: f64, side: f64, length: f64, level: f64, speed: Option<f64> },
}

/// An outflow: the water that passes `x[axis] = position` towards `side` (±1) is removed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutflowDescription {
    pub axis: usize,
    pub position: f64,
    pub side: f64,
}

/// `v` as a vector of `D` components, or an error naming `name`.
fn vector<const D: usize>(name: &str, v: &[f64]) -> Result<SVector<f64, D>> {
    if v.len() != D {
        return Err(MpsError::invalid(name, format!("{v:?}"), format!("{D} coordinates")));
    }
    Ok(SVector::from_column_slice(v))
}

fn bounds<const D: usize>(name: &str, lo: &[f64], hi: &[f64]) -> Result<Aabb<D>> {
    Ok(Aabb::new(vector(&format!("{name} lo"), lo)?, vector(&format!("{name} hi"), hi)?))
}

impl SceneDescription {
    /// The scene in `D` dimensions (`D` must equal `dim`), validated ([`Scene::validate`]).
    pub fn build<const D: usize>(&self) -> Result<Scene<D>> {
        if self.dim != D {
            return Err(MpsError::invalid("dim", self.dim, format!("{D} (this build)")));
        }
        if !(self.spacing.is_finite() && self.spacing > 0.0) {
            return Err(MpsError::invalid("spacing", self.spacing, "a finite spacing > 0 m"));
        }
        let l0 = self.spacing;
        let mut b = SceneBuilder::<D>::new(l0, self.wall_layers);
        if !self.periodic.is_empty() && self.periodic.len() != D {
            return Err(MpsError::invalid("periodic", format!("{:?}", self.periodic), format!("{D} entries, or none")));
        }
        for (k, p) in self.periodic.iter().enumerate() {
            if let Some([lo, hi]) = *p {
                b.periodic(k, lo, hi);
            }
        }
        match self.packing {
            PackingName::Square => {}
            PackingName::Hexagonal => {
                b.hexagonal_packing();
            }
            PackingName::Fcc => {
                b.face_centred_cubic_packing();
            }
        }
        if let Some(d) = &self.domain {
            b.domain(bounds("domain", &d.lo, &d.hi)?);
        }
        b.free_surface(self.free_surface);
        let mut total = 0.0;
        for s in &self.shapes {
            let bx = bounds::<D>("box", &s.lo, &s.hi)?;
            // count the lattice points before making them: a huge box must not exhaust memory
            // (a box holds its whole cells; a tank's walls cover its interior, wall_layers thick)
            let tank = matches!(s.kind, ShapeKind::Tank | ShapeKind::OpenTank);
            total += (0..D)
                .map(|k| {
                    let cells = (bx.hi[k] - bx.lo[k]) / l0;
                    if tank {
                        (cells - CELL_TOLERANCE).ceil().max(0.0) + 2.0 * self.wall_layers as f64
                    } else {
                        (cells + CELL_TOLERANCE).floor().max(0.0)
                    }
                })
                .product::<f64>();
            if total.is_nan() || total > MAX_PARTICLES as f64 {
                return Err(MpsError::invalid(
                    "scene",
                    format!("about {total:.3e} particles"),
                    format!("at most {MAX_PARTICLES} particles: smaller boxes or a larger spacing"),
                ));
            }
            match s.kind {
                ShapeKind::Water => b.add_water(bx),
                ShapeKind::Solid => b.add_solid(bx),
                ShapeKind::Tank => b.add_tank(bx, false),
                ShapeKind::OpenTank => b.add_tank(bx, true),
                ShapeKind::Inflow => b.fill(bx, Kind::Inflow),
            };
        }
        for (k, z) in self.zones.iter().enumerate() {
            let shape = match &z.shape {
                ZoneShapeDescription::Box { lo, hi } => ZoneShape::Box(bounds(&format!("zones[{k}]"), lo, hi)?),
                ZoneShapeDescription::Polygon { vertices } => ZoneShape::Polygon(vertices.clone()),
            };
            let m = z.medium;
            b.add_porous_zone(shape, Medium { porosity: m.porosity, a: m.a, b: m.b, gamma: m.gamma });
        }
        match &self.inflow {
            None => {}
            Some(InflowDescription::Reservoir { lo, hi, level }) => {
                b.inflow(Inflow::Reservoir(Reservoir { region: bounds("reservoir", lo, hi)?, level: *level }));
            }
            Some(InflowDescription::Buffer { axis, face, side, length, level, speed }) => {
                let (axis, face, side, length, level, speed) = (*axis, *face, *side, *length, *level, *speed);
                if axis + 1 >= D {
                    return Err(MpsError::invalid("inflow axis", axis, format!("a horizontal axis index below {}", D - 1)));
                }
                b.inflow(Inflow::Buffer(InflowBuffer { axis, face, side, length, level, speed }));
            }
        }
        if let Some(OutflowDescription { axis, position, side }) = self.outflow {
            b.add_outflow(axis, position, side);
        }
        b.build()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::examples;

    fn dam_break(l0: f64) -> SceneDescription {
        let l = (0.146 / l0).round() * l0;
        SceneDescription {
            spacing: l0,
            dim: 2,
            wall_layers: 4,
            free_surface: true,
            packing: PackingName::Square,
            shapes: vec![
                Shape { kind: ShapeKind::OpenTank, lo: vec![0.0, 0.0], hi: vec![4.0 * l, 2.0 * l] },
                Shape { kind: ShapeKind::Water, lo: vec![0.0, 0.0], hi: vec![l, 2.0 * l] },
            ],
            periodic: vec![],
            domain: None,
            zones: vec![],
            inflow: None,
            outflow: None,
        }
    }

    #[test]
    fn a_description_builds_the_scene_the_builder_builds() {
        let built = dam_break(0.02).build::<2>().unwrap();
        let reference = examples::dam_break_2d(0.02, 4);
        assert_eq!(built.particles.position, reference.particles.position);
        assert_eq!(built.particles.kind, reference.particles.kind);
        assert_eq!(built.domain.bounds, reference.domain.bounds);
        assert_eq!(built.solids, reference.solids);
    }

    #[test]
    fn every_field_survives_a_round_trip_through_json() {
        let mut d = dam_break(0.02);
        d.periodic = vec![None, None];
        d.domain = Some(Bounds { lo: vec![-0.1, -0.1], hi: vec![0.7, 0.8] });
        d.zones = vec![
            Zone {
                shape: ZoneShapeDescription::Box { lo: vec![0.3, 0.0], hi: vec![0.4, 0.1] },
                medium: MediumDescription { porosity: 0.4, a: 3.0, b: 5.0, gamma: 0.34 },
            },
            Zone {
                shape: ZoneShapeDescription::Polygon { vertices: vec![[0.4, 0.0], [0.5, 0.0], [0.45, 0.1]] },
                medium: MediumDescription { porosity: 0.5, a: 1.0, b: 2.0, gamma: 0.34 },
            },
        ];
        d.inflow = Some(InflowDescription::Buffer { axis: 0, face: 0.5, side: 1.0, length: 0.08, level: 0.2, speed: None });
        d.outflow = Some(OutflowDescription { axis: 0, position: -0.05, side: -1.0 });
        let text = serde_json::to_string(&d).unwrap();
        assert_eq!(serde_json::from_str::<SceneDescription>(&text).unwrap(), d);
        // the optional fields take their defaults when absent
        let minimal: SceneDescription = serde_json::from_str(r#"{"spacing": 0.02, "dim": 2}"#).unwrap();
        assert_eq!((minimal.wall_layers, minimal.free_surface, minimal.packing), (4, true, PackingName::Square));
    }

    #[test]
    fn an_unknown_field_or_kind_is_refused() {
        assert!(serde_json::from_str::<SceneDescription>(r#"{"spacing": 0.02, "dim": 2, "spacnig": 1}"#).is_err());
        let shape = r#"{"spacing": 0.02, "dim": 2, "shapes": [{"kind": "lava", "lo": [0, 0], "hi": [1, 1]}]}"#;
        assert!(serde_json::from_str::<SceneDescription>(shape).is_err());
    }

    /// The `InvalidParameter` error's name, or a panic.
    fn refused(d: &SceneDescription) -> String {
        match d.build::<2>() {
            Err(MpsError::InvalidParameter { name, .. }) => name,
            other => panic!("expected an invalid parameter, got {other:?}"),
        }
    }

    #[test]
    fn bad_descriptions_are_refused_naming_the_field() {
        let mut d = dam_break(0.02);
        d.shapes[1].hi = vec![0.1, 0.2, 0.3];
        assert_eq!(refused(&d), "box hi");
        let mut d = dam_break(0.02);
        d.dim = 3;
        assert_eq!(refused(&d), "dim");
        let mut d = dam_break(0.02);
        d.spacing = f64::NAN;
        assert_eq!(refused(&d), "spacing");
        let mut d = dam_break(0.02);
        d.periodic = vec![None];
        assert_eq!(refused(&d), "periodic");
        let mut d = dam_break(0.02);
        d.shapes.push(Shape { kind: ShapeKind::Water, lo: vec![0.0, 0.0], hi: vec![1e3, 1e3] });
        assert_eq!(refused(&d), "scene");
        let mut d = dam_break(0.02);
        d.inflow = Some(InflowDescription::Buffer { axis: 1, face: 0.5, side: 1.0, length: 0.08, level: 0.2, speed: None });
        assert_eq!(refused(&d), "inflow axis");
        // and what Scene::validate checks: two shapes on top of each other
        let mut d = dam_break(0.02);
        d.shapes.push(d.shapes[1].clone());
        let name = refused(&d);
        assert!(name.starts_with("positions[") && name.contains(" and "), "{name}");
    }

    /// A shape is named by its kind and its place among the shapes, as the scene lists them.
    #[test]
    fn a_thin_shape_is_refused_by_its_place_among_the_shapes() {
        let mut d = dam_break(0.01);
        d.shapes[1].hi = vec![0.005, 0.3];
        assert_eq!(refused(&d), "water box 1");
        d.shapes[1].hi = vec![0.15, 0.3];
        d.shapes[0].hi = vec![0.6, 0.0099];
        assert_eq!(refused(&d), "open tank 0");
    }
}
