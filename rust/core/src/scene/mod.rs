//! A validated description of what to simulate: particles, domain, solids, and what the scene contains.

use crate::boundaries::open::{Inflow, InflowBuffer, Outflow, Reservoir};
use crate::domain::{Aabb, Domain};
use crate::effects::porous::{Medium, PorousZone, ZoneShape};
use crate::error::{MpsError, Result};
use crate::kernel::Packing;
use crate::neighbors::NeighborList;
use crate::particles::{Kind, Particles};
use description::PackingName;
use nalgebra::SVector;

pub mod description;
pub use description::SceneDescription;

/// Everything the engine needs to know about a scene. Build it (the Python `Scene` does), then
/// [`Scene::validate`] it; `Simulation::new` validates again.
#[derive(Debug, Clone)]
pub struct Scene<const D: usize> {
    /// Particle spacing l0 [m].
    pub spacing: f64,
    pub particles: Particles<D>,
    pub domain: Domain<D>,
    /// Boxes filled by wall particles: a fluid particle inside one has gone through a wall.
    pub solids: Vec<Aabb<D>>,
    /// Whether the scene has a free surface to detect (false for a closed duct).
    pub free_surface: bool,
    /// Media of the porous zones; `media[0]` is free water.
    pub media: Vec<Medium>,
    /// Porous zones (later zones win where they overlap).
    pub zones: Vec<PorousZone<D>>,
    /// An inflow holding a water level: a buffer of moving inflow particles or a reservoir.
    pub inflow: Option<Inflow<D>>,
    /// An outflow removing the water that passes it.
    pub outflow: Option<Outflow>,
    /// The lattice the particles start on (n0 and λ are that lattice's).
    pub packing: Packing,
}

impl<const D: usize> Scene<D> {
    /// Checks the spacing, that every position is finite and inside the domain (along bounded axes),
    /// and that no two particles are closer than 0.75 spacings (shapes on one lattice are a spacing
    /// apart; overlapping shapes on offset lattices come as close as 0.71).
    pub fn validate(&self) -> Result<()> {
        if !(self.spacing.is_finite() && self.spacing > 0.0) {
            return Err(MpsError::invalid("spacing", self.spacing, "a finite spacing > 0 m"));
        }
        if let Packing::FaceCentredCubic { a } = self.packing {
            if D != 3 {
                return Err(MpsError::invalid("packing", "fcc", "'square' or 'hexagonal' in 2-D (the face-centred cubic packing is 3-D)"));
            }
            if !(a > 0.0 && a.is_finite()) {
                return Err(MpsError::invalid("packing", format!("fcc a = {a}"), "a spacing > 0"));
            }
            if self.inflow.is_some() {
                return Err(MpsError::invalid("packing", "fcc", "'square' with an inflow (its new particles come on the square lattice)"));
            }
            if let Some(k) = (0..D).find(|&k| self.domain.periodic[k]) {
                return Err(MpsError::invalid("packing", "fcc", format!("'square' with a periodic axis (axis {k} is periodic)")));
            }
        }
        if let Packing::Hexagonal { a, b } = self.packing {
            if D != 2 {
                return Err(MpsError::invalid("packing", "hexagonal", "'square' or 'fcc' in 3-D (the hexagonal packing is 2-D)"));
            }
            if !(a > 0.0 && b > 0.0 && a.is_finite() && b.is_finite()) {
                return Err(MpsError::invalid("packing", format!("hexagonal a = {a}, b = {b}"), "spacings > 0"));
            }
            if let Some(Inflow::Reservoir(_)) = self.inflow {
                return Err(MpsError::invalid(
                    "packing",
                    "hexagonal",
                    "'square' with a reservoir inflow (its new particles come on the square lattice; an inflow buffer keeps the hexagonal one)",
                ));
            }
            if self.domain.periodic[D - 1] {
                return Err(MpsError::invalid("packing", "hexagonal", "'square' with a periodic vertical axis"));
            }
        }
        let n = self.particles.len();
        let p = &self.particles;
        if p.velocity.len() != n || p.pressure.len() != n || p.kind.len() != n || p.medium.len() != n {
            return Err(MpsError::invalid("particles", n, "arrays of equal length"));
        }
        if p.count(Kind::Fluid) == 0 {
            return Err(MpsError::invalid("particles", "no fluid particle", "at least one fluid particle"));
        }
        for k in 0..D {
            let (lo, hi) = (self.domain.bounds.lo[k], self.domain.bounds.hi[k]);
            if !(lo.is_finite() && hi.is_finite() && hi > lo && (hi - lo).is_finite()) {
                return Err(MpsError::invalid(
                    format!("domain axis {k}"),
                    format!("[{lo}, {hi}]"),
                    "finite bounds with hi > lo and a finite length",
                ));
            }
            if self.domain.periodic[k] && self.domain.length(k) < 3.0 * self.spacing {
                return Err(MpsError::invalid(
                    format!("periodic length along axis {k}"),
                    self.domain.length(k),
                    "at least 3 particle spacings",
                ));
            }
        }
        for (i, x) in p.position.iter().enumerate() {
            if x.iter().any(|v| !v.is_finite()) {
                return Err(MpsError::invalid(format!("positions[{i}]"), format!("{:?}", x.as_slice()), "finite coordinates"));
            }
            if let Some(k) =
                (0..D).find(|&k| !self.domain.periodic[k] && (x[k] < self.domain.bounds.lo[k] || x[k] > self.domain.bounds.hi[k]))
            {
                return Err(MpsError::invalid(
                    format!("positions[{i}]"),
                    format!("{:?}", x.as_slice()),
                    format!("inside the domain: axis {k} in [{}, {}]", self.domain.bounds.lo[k], self.domain.bounds.hi[k]),
                ));
            }
            if self
                .domain
                .periodic
                .iter()
                .enumerate()
                .any(|(k, &per)| per && (x[k] < self.domain.bounds.lo[k] || x[k] >= self.domain.bounds.hi[k]))
            {
                return Err(MpsError::invalid(
                    format!("positions[{i}]"),
                    format!("{:?}", x.as_slice()),
                    "inside [lo, hi) along periodic axes",
                ));
            }
        }
        if self.media.first() != Some(&Medium::FREE_WATER) {
            return Err(MpsError::invalid("media[0]", format!("{:?}", self.media.first()), "free water (n = 1, a = b = 0, γ = 0.34)"));
        }
        for (k, m) in self.media.iter().enumerate() {
            m.validate(k)?;
        }
        for (k, z) in self.zones.iter().enumerate() {
            if z.medium as usize >= self.media.len() {
                return Err(MpsError::invalid(format!("zones[{k}].medium"), z.medium, format!("an index below {}", self.media.len())));
            }
            if let ZoneShape::Polygon(v) = &z.shape {
                if D != 2 {
                    return Err(MpsError::invalid(format!("zones[{k}]"), "a polygon", "polygons only in 2-D (use a box)"));
                }
                if v.len() < 3 || v.iter().flatten().any(|c| !c.is_finite()) {
                    return Err(MpsError::invalid(format!("zones[{k}]"), format!("{} vertices", v.len()), "at least 3 finite vertices"));
                }
            }
        }
        match &self.inflow {
            Some(Inflow::Reservoir(r)) if !(r.level > r.region.lo[D - 1] && r.level <= r.region.hi[D - 1] && r.level.is_finite()) => {
                return Err(MpsError::invalid("reservoir level", r.level, "a level inside the reservoir's box"));
            }
            Some(Inflow::Reservoir(_)) => {}
            Some(Inflow::Buffer(b)) => {
                if b.axis >= D - 1 || b.side.abs() != 1.0 || !b.face.is_finite() {
                    return Err(MpsError::invalid(
                        "inflow",
                        format!("axis {}, side {}", b.axis, b.side),
                        format!("a horizontal axis below {} and a side of +1 or -1", D - 1),
                    ));
                }
                if !(b.length.is_finite() && b.length >= 2.0 * self.spacing) {
                    return Err(MpsError::invalid(
                        "inflow length",
                        b.length,
                        "a buffer at least 2 spacings thick (it should cover the largest effective radius)",
                    ));
                }
                if !b.level.is_finite() {
                    return Err(MpsError::invalid("inflow level", b.level, "a finite height in metres"));
                }
                if b.speed.is_some_and(|v| !v.is_finite()) {
                    return Err(MpsError::invalid(
                        "inflow speed",
                        format!("{:?}", b.speed),
                        "a finite speed in m/s, or none (extrapolated)",
                    ));
                }
                if p.count(Kind::Inflow) == 0 {
                    return Err(MpsError::invalid("inflow", "no inflow particles", "a buffer region that holds at least one particle"));
                }
            }
            None => {}
        }
        if let Some(f) = &self.outflow {
            if f.axis >= D || f.side.abs() != 1.0 || !f.position.is_finite() {
                return Err(MpsError::invalid(
                    "outflow",
                    format!("axis {}, side {}", f.axis, f.side),
                    format!("an axis below {D} and a side of +1 or -1"),
                ));
            }
        }
        let min_distance = 0.75 * self.spacing;
        let mut list = NeighborList::default();
        list.build(&p.position, &self.domain, min_distance, n > 20_000);
        if let Some(i) = (0..n).find(|&i| list.count(i) > 0) {
            let j = list.of(i)[0] as usize;
            let d = self.domain.displacement(&p.position[i], &p.position[j]).norm();
            return Err(MpsError::invalid(
                format!("positions[{i}] and positions[{j}]"),
                format!("{d:.3e} m apart"),
                format!("particles at least 0.75 spacings ({min_distance:.3e} m) apart: do two shapes overlap?"),
            ));
        }
        Ok(())
    }
}

/// How far (in spacings) a box may fall short of a whole number of cells and still hold them all:
/// a box of exactly k spacings holds k cells whatever the rounding of its bounds.
pub const CELL_TOLERANCE: f64 = 1e-9;

/// The whole cells of side `l0` in `length`: `floor(length / l0)` (to [`CELL_TOLERANCE`]).
pub fn whole_cells(length: f64, l0: f64) -> usize {
    (length / l0 + CELL_TOLERANCE).floor().max(0.0) as usize
}

/// The cells of side `l0` that cover `length`: `ceil(length / l0)` (to [`CELL_TOLERANCE`]).
pub fn covering_cells(length: f64, l0: f64) -> usize {
    (length / l0 - CELL_TOLERANCE).ceil().max(0.0) as usize
}

/// Builds scenes from boxes on a lattice of spacing l0: each particle stands for the cell (square
/// or cube) of side l0 around it, and a box `[lo, hi]` holds the lattice sites whose cells lie
/// inside it — `lo + (k + ½) l0` for `k < floor((hi − lo) / l0)` along each axis (to
/// [`CELL_TOLERANCE`]) on the square lattice, so two boxes side by side never overlap. A tank's
/// walls are the layers of cells outside its interior, which they cover whole. A shape thinner
/// than one spacing along an axis holds no cell and is refused by [`SceneBuilder::build`]
/// ([`MpsError::thinner_than_spacing`], naming it by its place among the shapes added).
#[derive(Debug, Clone)]
pub struct SceneBuilder<const D: usize> {
    spacing: f64,
    layers: usize,
    particles: Particles<D>,
    solids: Vec<Aabb<D>>,
    periodic: [Option<(f64, f64)>; D],
    domain: Option<Aabb<D>>,
    free_surface: bool,
    media: Vec<Medium>,
    zones: Vec<PorousZone<D>>,
    inflow: Option<Inflow<D>>,
    outflow: Option<Outflow>,
    /// The lattice the shapes are filled with.
    packing_name: PackingName,
    /// Shapes added so far (their indices name them in errors).
    shapes: usize,
    /// The first shape refused (thinner than a spacing), returned by `build`.
    refused: Option<MpsError>,
}

impl<const D: usize> SceneBuilder<D> {
    /// `layers`: number of wall layers (one pressure layer plus dummies); it should cover the largest
    /// effective radius: `ceil(r_e / l0)`, 4 for r_e = 3.1 l0.
    pub fn new(spacing: f64, layers: usize) -> Self {
        SceneBuilder {
            spacing,
            layers: layers.max(1),
            particles: Particles::default(),
            solids: Vec::new(),
            periodic: [None; D],
            domain: None,
            free_surface: true,
            media: vec![Medium::FREE_WATER],
            zones: Vec::new(),
            inflow: None,
            outflow: None,
            packing_name: PackingName::Square,
            shapes: 0,
            refused: None,
        }
    }

    /// Counts a new shape (`what`: its name in errors) and refuses it if it is thinner than a
    /// spacing along an axis; whether it may be filled.
    fn new_shape(&mut self, what: &str, b: &Aabb<D>) -> bool {
        let index = self.shapes;
        self.shapes += 1;
        let l0 = self.spacing;
        match (0..D).find(|&k| !(b.hi[k] - b.lo[k] >= l0 * (1.0 - CELL_TOLERANCE))) {
            Some(axis) => {
                if self.refused.is_none() {
                    self.refused = Some(MpsError::thinner_than_spacing(what, index, axis, b.hi[axis] - b.lo[axis], l0));
                }
                false
            }
            None => true,
        }
    }

    /// Packs the particles of the shapes added after this call on the hexagonal lattice
    /// ([`Packing::hexagonal`], 2-D; set any periodic axis first: the lattice is fitted to it),
    /// one lattice for the whole scene — water and walls alike — anchored at the origin.
    pub fn hexagonal_packing(&mut self) -> &mut Self {
        self.packing_name = PackingName::Hexagonal;
        self
    }

    /// Packs the particles of the shapes added after this call on the face-centred cubic lattice
    /// ([`Packing::face_centred_cubic`], 3-D, no periodic axis; its close-packed layers
    /// horizontal), one lattice for the whole scene anchored at the origin, as
    /// [`SceneBuilder::hexagonal_packing`] in 2-D.
    pub fn face_centred_cubic_packing(&mut self) -> &mut Self {
        self.packing_name = PackingName::Fcc;
        self
    }

    /// The packing the shapes are filled with.
    fn packing(&self) -> Packing {
        match self.packing_name {
            PackingName::Square => Packing::Square,
            PackingName::Hexagonal => Packing::hexagonal(self.spacing, self.periodic[0].map(|(lo, hi)| hi - lo)),
            PackingName::Fcc => Packing::face_centred_cubic(self.spacing),
        }
    }

    /// Whether walls and water share one lattice anchored at the origin (every packing but the
    /// square one, whose boxes each anchor their own).
    fn on_one_lattice(&self) -> bool {
        self.packing_name != PackingName::Square
    }

    /// A reservoir of water filling `region` up to `level`, held at that level (the inflow).
    pub fn add_reservoir(&mut self, region: Aabb<D>, level: f64) -> &mut Self {
        let mut water = region;
        water.hi[D - 1] = level;
        self.add_water(water);
        self.inflow = Some(Inflow::Reservoir(Reservoir { region, level }));
        self
    }

    /// A buffer of inflow particles filling `region` (from the floor up to the level to hold, its
    /// top), entering the domain through its face on the side opposite `side` along `axis`
    /// (`side` +1: the buffer is at larger coordinates than its face and the water flows towards
    /// −x). `speed`: given inflow speed, or `None` to extrapolate it from the fluid in front.
    pub fn add_inflow_buffer(&mut self, region: Aabb<D>, axis: usize, side: f64, speed: Option<f64>) -> &mut Self {
        self.fill(region, Kind::Inflow);
        let face = if side > 0.0 { region.lo[axis] } else { region.hi[axis] };
        let length = region.hi[axis] - region.lo[axis];
        self.inflow = Some(Inflow::Buffer(InflowBuffer { axis, face, side, length, level: region.hi[D - 1], speed }));
        self
    }

    /// Sets the inflow as given (its particles or water are added as shapes: see
    /// [`SceneBuilder::add_reservoir`] and [`SceneBuilder::add_inflow_buffer`] for the forms that add them).
    pub fn inflow(&mut self, inflow: Inflow<D>) -> &mut Self {
        self.inflow = Some(inflow);
        self
    }

    /// Removes the fluid that passes `x[axis] = position` towards `side` (−1: smaller coordinates).
    pub fn add_outflow(&mut self, axis: usize, position: f64, side: f64) -> &mut Self {
        self.outflow = Some(Outflow { axis, position, side });
        self
    }

    /// Makes `axis` periodic with period `[lo, hi)`.
    pub fn periodic(&mut self, axis: usize, lo: f64, hi: f64) -> &mut Self {
        self.periodic[axis] = Some((lo, hi));
        self
    }

    /// Whether the scene has a free surface (default true).
    pub fn free_surface(&mut self, on: bool) -> &mut Self {
        self.free_surface = on;
        self
    }

    /// Sets the domain explicitly (default: the particles' bounding box, one spacing wider, with as
    /// much again above it for splashes).
    pub fn domain(&mut self, bounds: Aabb<D>) -> &mut Self {
        self.domain = Some(bounds);
        self
    }

    /// Adds a porous zone filled with `medium` (later zones win where they overlap).
    pub fn add_porous_zone(&mut self, shape: ZoneShape<D>, medium: Medium) -> &mut Self {
        let index = match self.media.iter().position(|m| *m == medium) {
            Some(k) => k,
            None => {
                self.media.push(medium);
                self.media.len() - 1
            }
        };
        self.zones.push(PorousZone { shape, medium: index as u16 });
        self
    }

    /// Lattice points filling `b`: on the square lattice `lo + (k + ½) l0` for the
    /// [`whole_cells`] of each axis (the sites whose cells lie inside `b`); on the hexagonal one
    /// the sites `((i + ¼ + ½ (j mod 2)) a, (j + ½) b)` (shifted by a periodic axis' start) with
    /// `lo ≤ x < hi`, and on the face-centred cubic one [`face_centred_cubic_sites`]. (The
    /// hexagonal lattice is one lattice anchored at the origin, whose rows are staggered by half a
    /// site: no box face holds whole cells of both rows, and the half-open rule gives each site to
    /// exactly one of two boxes side by side; so is the face-centred cubic one.)
    fn lattice(&self, b: &Aabb<D>) -> Vec<SVector<f64, D>> {
        if let Packing::Hexagonal { a, b: row } = self.packing() {
            if D == 2 {
                let x0 = self.periodic[0].map_or(0.0, |(lo, _)| lo);
                let mut out = Vec::new();
                let (j0, j1) = ((b.lo[1] / row - 0.5).floor() as i64 - 1, (b.hi[1] / row - 0.5).ceil() as i64 + 1);
                for j in j0..=j1 {
                    let y = (j as f64 + 0.5) * row;
                    if y < b.lo[1] || y >= b.hi[1] {
                        continue;
                    }
                    let shift = 0.25 + 0.5 * j.rem_euclid(2) as f64;
                    let (i0, i1) = (((b.lo[0] - x0) / a - shift).floor() as i64 - 1, ((b.hi[0] - x0) / a - shift).ceil() as i64 + 1);
                    for i in i0..=i1 {
                        let x = x0 + (i as f64 + shift) * a;
                        if x >= b.lo[0] && x < b.hi[0] {
                            let mut p = SVector::zeros();
                            p[0] = x;
                            p[1] = y;
                            out.push(p);
                        }
                    }
                }
                return out;
            }
        }
        if let Packing::FaceCentredCubic { a } = self.packing() {
            if D == 3 {
                return face_centred_cubic_sites(a, b);
            }
        }
        let l0 = self.spacing;
        let counts: [usize; D] = std::array::from_fn(|k| whole_cells(b.hi[k] - b.lo[k], l0));
        square_sites(&b.lo, &counts, l0).map(|(x, _)| x).collect()
    }

    /// Fills a box with water.
    pub fn add_water(&mut self, b: Aabb<D>) -> &mut Self {
        self.fill(b, Kind::Fluid)
    }

    /// Fills a box with particles of one kind on the lattice.
    pub fn fill(&mut self, b: Aabb<D>, kind: Kind) -> &mut Self {
        let what = match kind {
            Kind::Fluid => "water box",
            Kind::Inflow => "inflow box",
            Kind::Wall | Kind::Dummy => "solid box",
        };
        if !self.new_shape(what, &b) {
            return self;
        }
        for x in self.lattice(&b) {
            self.particles.push(x, kind);
        }
        self
    }

    /// Fills a box with wall particles: the outer layer (along bounded axes) takes part in the
    /// pressure equation, the inner ones are dummies.
    pub fn add_solid(&mut self, b: Aabb<D>) -> &mut Self {
        if !self.new_shape("solid box", &b) {
            return self;
        }
        let l0 = self.spacing;
        // the solid the particles fill: on the square lattice its whole cells
        let mut solid = b;
        if self.on_one_lattice() {
            for x in self.lattice(&b) {
                let depth = (0..D)
                    .filter(|&k| self.periodic[k].is_none())
                    .map(|k| (x[k] - b.lo[k]).min(b.hi[k] - x[k]))
                    .fold(f64::INFINITY, f64::min);
                let kind = if depth < l0 { Kind::Wall } else { Kind::Dummy };
                self.particles.push(x, kind);
            }
        } else {
            let counts: [usize; D] = std::array::from_fn(|k| whole_cells(b.hi[k] - b.lo[k], l0));
            for (x, index) in square_sites(&b.lo, &counts, l0) {
                // the outer layer along the bounded axes
                let outer = (0..D).any(|k| self.periodic[k].is_none() && (index[k] == 0 || index[k] + 1 == counts[k]));
                self.particles.push(x, if outer { Kind::Wall } else { Kind::Dummy });
            }
            for k in 0..D {
                if !is_whole(b.hi[k] - b.lo[k], l0) {
                    solid.hi[k] = b.lo[k] + counts[k] as f64 * l0;
                }
            }
        }
        for k in 0..D {
            if self.periodic[k].is_none() {
                solid.lo[k] += self.notch_depth();
                solid.hi[k] -= self.notch_depth();
            }
        }
        self.solids.push(solid);
        self
    }

    /// How far the penetration check's solids stand back from a wall's face: 0 on the square
    /// lattice; half a spacing on the others: the hexagonal lattice's wall sites alternate 0.27 and
    /// 0.80 l0 behind the face, leaving notches 1.86 l0 wide that water enters without passing the
    /// wall, and so do the face-centred cubic lattice's, whose rows are the hexagonal lattice's.
    fn notch_depth(&self) -> f64 {
        if self.on_one_lattice() { 0.5 * self.spacing } else { 0.0 }
    }

    /// Walls of `layers` layers around the box `interior` (open at the top when `open_top`; the last
    /// axis is vertical). The layer touching the interior is the pressure layer. Periodic axes get
    /// no walls. On the square lattice (anchored at `interior.lo`) the interior is covered by
    /// whole cells — [`covering_cells`] along each axis, so the walls' cells lie outside it (a
    /// tank 28.1 spacings wide has its walls 29 cells apart) — and the walls are the `layers`
    /// cells beyond them.
    pub fn add_tank(&mut self, interior: Aabb<D>, open_top: bool) -> &mut Self {
        if !self.new_shape(if open_top { "open tank" } else { "tank" }, &interior) {
            return self;
        }
        let l0 = self.spacing;
        let thick = self.layers as f64 * l0;
        let mut outer = interior;
        // the interior's extent in whole cells (its own bounds where it is a whole number of them)
        let mut inner = interior;
        if !self.on_one_lattice() {
            for k in 0..D {
                let length = interior.hi[k] - interior.lo[k];
                if !is_whole(length, l0) {
                    inner.hi[k] = interior.lo[k] + covering_cells(length, l0) as f64 * l0;
                }
            }
        }
        for k in 0..D {
            if self.periodic[k].is_none() {
                outer.lo[k] -= thick;
                outer.hi[k] = inner.hi[k] + thick;
            }
        }
        if open_top {
            outer.hi[D - 1] = inner.hi[D - 1];
        }
        if self.on_one_lattice() {
            for x in self.lattice(&outer) {
                let outside = (0..D).map(|k| (interior.lo[k] - x[k]).max(x[k] - interior.hi[k]).max(0.0)).fold(0.0, f64::max);
                if outside == 0.0 {
                    continue;
                }
                let kind = if outside < l0 { Kind::Wall } else { Kind::Dummy };
                self.particles.push(x, kind);
            }
        } else {
            let layers = self.layers;
            let inside: [usize; D] = std::array::from_fn(|k| covering_cells(interior.hi[k] - interior.lo[k], l0));
            let counts: [usize; D] = std::array::from_fn(|k| {
                let walls = if self.periodic[k].is_some() {
                    0
                } else if open_top && k == D - 1 {
                    layers
                } else {
                    2 * layers
                };
                inside[k] + walls
            });
            for (x, index) in square_sites(&outer.lo, &counts, l0) {
                // how many cells outside the interior (along the axis where it is most outside)
                let outside = (0..D)
                    .filter(|&k| self.periodic[k].is_none())
                    .map(|k| if index[k] < layers { layers - index[k] } else { (index[k] + 1).saturating_sub(layers + inside[k]) })
                    .max()
                    .unwrap_or(0);
                if outside == 0 {
                    continue;
                }
                self.particles.push(x, if outside == 1 { Kind::Wall } else { Kind::Dummy });
            }
        }
        // one solid slab per wall, for the penetration check
        for k in 0..D {
            if self.periodic[k].is_some() {
                continue;
            }
            for side in 0..2 {
                if open_top && k == D - 1 && side == 1 {
                    continue;
                }
                let mut slab = outer;
                if side == 0 {
                    slab.hi[k] = interior.lo[k] - self.notch_depth();
                } else {
                    slab.lo[k] = inner.hi[k] + self.notch_depth();
                }
                self.solids.push(slab);
            }
        }
        self
    }

    /// The scene (validated); refused if a shape was thinner than a spacing (the first such).
    pub fn build(&self) -> Result<Scene<D>> {
        if let Some(e) = &self.refused {
            return Err(e.clone());
        }
        let l0 = self.spacing;
        let bounds = match self.domain {
            Some(b) => b,
            None => {
                let mut lo = self.particles.position.iter().fold(SVector::<f64, D>::repeat(f64::INFINITY), |a, b| a.inf(b));
                let mut hi = self.particles.position.iter().fold(SVector::<f64, D>::repeat(f64::NEG_INFINITY), |a, b| a.sup(b));
                let height = hi[D - 1] - lo[D - 1];
                lo.add_scalar_mut(-l0);
                hi.add_scalar_mut(l0);
                hi[D - 1] += height.max(l0);
                Aabb::new(lo, hi)
            }
        };
        let mut bounds = bounds;
        let mut periodic = [false; D];
        for k in 0..D {
            if let Some((lo, hi)) = self.periodic[k] {
                bounds.lo[k] = lo;
                bounds.hi[k] = hi;
                periodic[k] = true;
            }
        }
        let scene = Scene {
            spacing: l0,
            particles: self.particles.clone(),
            domain: Domain::new(bounds, periodic),
            solids: self.solids.clone(),
            free_surface: self.free_surface,
            media: self.media.clone(),
            zones: self.zones.clone(),
            inflow: self.inflow,
            outflow: self.outflow,
            packing: self.packing(),
        };
        scene.validate()?;
        Ok(scene)
    }
}

/// Whether `length` is a whole number of cells of side `l0` (to [`CELL_TOLERANCE`]).
fn is_whole(length: f64, l0: f64) -> bool {
    whole_cells(length, l0) == covering_cells(length, l0)
}

/// The sites of the face-centred cubic lattice of nearest-neighbour distance `a` inside `b`
/// (`lo ≤ x < hi`), its close-packed (111) layers horizontal: layer `k` at `z = (k + ½) c`
/// (`c = a √(2/3)`) is the hexagonal lattice of [`Packing::hexagonal`]'s layout — rows `a √3/2`
/// apart along y, every other one shifted by `a/2` — moved by `(k mod 3) (a/2, a √3/6)`, the
/// ABC stacking.
fn face_centred_cubic_sites<const D: usize>(a: f64, b: &Aabb<D>) -> Vec<SVector<f64, D>> {
    let (row, c) = (a * 3f64.sqrt() / 2.0, a * (2.0f64 / 3.0).sqrt());
    let span =
        |lo: f64, hi: f64, step: f64, offset: f64| ((lo - offset) / step).floor() as i64 - 1..=((hi - offset) / step).ceil() as i64 + 1;
    let mut out = Vec::new();
    for k in span(b.lo[2], b.hi[2], c, 0.5 * c) {
        let m = k.rem_euclid(3) as f64;
        let (sx, sy) = (m * 0.5 * a, m * a * 3f64.sqrt() / 6.0);
        for j in span(b.lo[1], b.hi[1], row, 0.5 * row + sy) {
            let shift = 0.25 + 0.5 * j.rem_euclid(2) as f64;
            for i in span(b.lo[0], b.hi[0], a, shift * a + sx) {
                let site = [(i as f64 + shift) * a + sx, (j as f64 + 0.5) * row + sy, (k as f64 + 0.5) * c];
                let x = SVector::from_fn(|q, _| site[q]);
                if (0..D).all(|q| x[q] >= b.lo[q] && x[q] < b.hi[q]) {
                    out.push(x);
                }
            }
        }
    }
    out
}

/// The sites of the square lattice `lo + (k + ½) l0` for `k < counts` along each axis, axis 0
/// fastest, each with its index.
fn square_sites<const D: usize>(lo: &SVector<f64, D>, counts: &[usize; D], l0: f64) -> impl Iterator<Item = (SVector<f64, D>, [usize; D])> {
    let total: usize = counts.iter().product();
    let lo = *lo;
    let counts = *counts;
    (0..total).map(move |flat| {
        let mut rest = flat;
        let mut x = SVector::zeros();
        let mut index = [0; D];
        for k in 0..D {
            index[k] = rest % counts[k];
            x[k] = lo[k] + (index[k] as f64 + 0.5) * l0;
            rest /= counts[k];
        }
        (x, index)
    })
}

/// Test and benchmark scenes.
pub mod examples {
    use super::*;

    /// 2-D dam break in the Koshizuka & Oka (1996) geometry: a water column `L × 2L`
    /// (L = 0.146 m, rounded to whole spacings) at the left of a tank `4L` wide and `2L` high.
    pub fn dam_break_2d(l0: f64, layers: usize) -> Scene<2> {
        let n = (0.146 / l0).round();
        let l = n * l0;
        let mut b = SceneBuilder::<2>::new(l0, layers);
        b.add_tank(Aabb::new(SVector::from([0.0, 0.0]), SVector::from([4.0 * l, 2.0 * l])), true);
        b.add_water(Aabb::new(SVector::from([0.0, 0.0]), SVector::from([l, 2.0 * l])));
        b.build().expect("dam-break scene is valid")
    }

    /// 3-D dam break: the 2-D geometry extruded `width` deep between side walls.
    pub fn dam_break_3d(l0: f64, layers: usize, width: f64) -> Scene<3> {
        let n = (0.146 / l0).round();
        let l = n * l0;
        let mut b = SceneBuilder::<3>::new(l0, layers);
        b.add_tank(Aabb::new(SVector::from([0.0, 0.0, 0.0]), SVector::from([4.0 * l, width, 2.0 * l])), true);
        b.add_water(Aabb::new(SVector::from([0.0, 0.0, 0.0]), SVector::from([l, width, 2.0 * l])));
        b.build().expect("3-D dam-break scene is valid")
    }

    /// 2-D tank `width` wide with water `depth` deep, at rest.
    pub fn hydrostatic_tank_2d(l0: f64, layers: usize, width: f64, depth: f64) -> Scene<2> {
        let mut b = SceneBuilder::<2>::new(l0, layers);
        b.add_tank(Aabb::new(SVector::from([0.0, 0.0]), SVector::from([width, 2.0 * depth])), true);
        b.add_water(Aabb::new(SVector::from([0.0, 0.0]), SVector::from([width, depth])));
        b.build().expect("tank scene is valid")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::{KernelConstants, smooth_weight};
    use crate::operators::Stencil;

    fn hexagonal_tank(l0: f64) -> Scene<2> {
        let mut b = SceneBuilder::<2>::new(l0, 4);
        b.hexagonal_packing();
        b.add_tank(Aabb::new(SVector::from([0.0, 0.0]), SVector::from([0.3, 0.3])), true);
        b.add_water(Aabb::new(SVector::from([0.0, 0.0]), SVector::from([0.3, 0.15])));
        b.build().expect("hexagonal tank is valid")
    }

    /// Water and walls on one hexagonal lattice: every particle's nearest neighbour is a (or the
    /// row-to-row distance) away, and an interior water particle has exactly the lattice's n0 —
    /// for eq. (7)'s weight and for the smooth one — so the water starts at its reference density.
    #[test]
    fn a_hexagonal_tank_is_one_lattice_and_its_interior_has_the_lattices_n0() {
        let l0 = 0.01;
        let scene = hexagonal_tank(l0);
        let Packing::Hexagonal { a, b } = scene.packing else { panic!("not hexagonal") };
        assert!((a * b - l0 * l0).abs() < 1e-12 * l0 * l0, "one particle per l0²");
        let p = &scene.particles;
        let mut list = NeighborList::default();
        list.build(&p.position, &scene.domain, 2.1 * l0, false);
        let stencil = Stencil { positions: &p.position, kinds: &p.kind, domain: &scene.domain, neighbors: &list, parallel: false };
        let nearest = (a * a / 4.0 + b * b).sqrt().min(a);
        for i in 0..p.len() {
            let mut closest = f64::INFINITY;
            stencil.for_neighbors(i, 2.1 * l0, |_, rij, _| closest = closest.min(rij.norm()));
            assert!(closest >= nearest * (1.0 - 1e-9), "particle {i}: a neighbour {closest} away, the lattice's nearest is {nearest}");
        }
        let kernel = KernelConstants::from_packing(scene.packing, 2, l0, 2.1 * l0);
        let centre = (0..p.len())
            .filter(|&i| p.kind[i] == Kind::Fluid)
            .min_by(|&i, &j| {
                let d = |k: usize| (p.position[k] - SVector::from([0.15, 0.07])).norm();
                d(i).total_cmp(&d(j))
            })
            .unwrap();
        let (mut n, mut ns) = (0.0, 0.0);
        stencil.for_neighbors(centre, kernel.re, |_, rij, w| {
            n += w;
            ns += smooth_weight(rij.norm(), kernel.re);
        });
        assert!((n - kernel.n0).abs() < 1e-12 * kernel.n0, "{n} vs {}", kernel.n0);
        assert!((ns - kernel.smooth_n0).abs() < 1e-12 * kernel.smooth_n0, "{ns} vs {}", kernel.smooth_n0);
        // the penetration check stands half a spacing behind the faces (the notches of the wall)
        let right = scene.solids.iter().find(|b| b.lo[0] > 0.29).expect("right wall slab");
        assert!((right.lo[0] - (0.3 + 0.5 * l0)).abs() < 1e-12);
        assert_wall_layers(p, l0, |x| (-x[0]).max(x[0] - 0.3).max(-x[1]).max(0.0));
    }

    /// The walls on one lattice: the pressure layer within l0 of the interior, dummies behind it,
    /// water inside (`outside`: how far a position lies outside the interior).
    fn assert_wall_layers<const D: usize>(p: &Particles<D>, l0: f64, outside: impl Fn(&SVector<f64, D>) -> f64) {
        for i in 0..p.len() {
            let outside = outside(&p.position[i]);
            match p.kind[i] {
                Kind::Wall => assert!(outside > 0.0 && outside < l0, "wall particle {i}, {outside} outside"),
                Kind::Dummy => assert!(outside >= l0, "dummy {i}, {outside} outside"),
                _ => assert_eq!(outside, 0.0, "particle {i}"),
            }
        }
    }

    /// Water and walls on one face-centred cubic lattice, as the hexagonal tank above in 3-D:
    /// every particle's nearest neighbour is a away and has twelve at a (the lattice is whole),
    /// the water holds one particle per l0³, and an interior particle has the lattice's n0.
    #[test]
    fn a_face_centred_cubic_tank_is_one_lattice_and_its_interior_has_the_lattices_n0() {
        let l0 = 0.02;
        let mut b = SceneBuilder::<3>::new(l0, 3);
        b.face_centred_cubic_packing();
        let (width, depth) = (0.2, 0.14);
        b.add_tank(Aabb::new(SVector::zeros(), SVector::from([width, 0.1, 0.3])), true);
        b.add_water(Aabb::new(SVector::zeros(), SVector::from([width, 0.1, depth])));
        let scene = b.build().expect("an fcc tank is valid");
        let Packing::FaceCentredCubic { a } = scene.packing else { panic!("not fcc") };
        assert!((a * a * a / 2f64.sqrt() - l0.powi(3)).abs() < 1e-12 * l0.powi(3), "one particle per l0³");
        let p = &scene.particles;
        let water = p.count(Kind::Fluid) as f64;
        // the water's box holds its volume in particles, to within the sites its faces cut
        // (a layer of the box's faces: ~ surface × l0 / l0³)
        let volume = width * 0.1 * depth;
        let faces = 2.0 * (width * 0.1 + width * depth + 0.1 * depth) / (l0 * l0);
        assert!((water - volume / l0.powi(3)).abs() < 0.5 * faces, "{water} particles for {} l0³", volume / l0.powi(3));
        let mut list = NeighborList::default();
        list.build(&p.position, &scene.domain, 2.1 * l0, false);
        let stencil = Stencil { positions: &p.position, kinds: &p.kind, domain: &scene.domain, neighbors: &list, parallel: false };
        let kernel = KernelConstants::from_packing(scene.packing, 3, l0, 2.1 * l0);
        let mut interior = 0;
        for i in 0..p.len() {
            let (mut closest, mut first_shell, mut n) = (f64::INFINITY, 0, 0.0);
            stencil.for_neighbors(i, 2.1 * l0, |_, rij, w| {
                let r = rij.norm();
                closest = closest.min(r);
                first_shell += usize::from(r < a * (1.0 + 1e-9));
                n += w;
            });
            assert!(closest >= a * (1.0 - 1e-9), "particle {i}: a neighbour {closest} away, the lattice's nearest is {a}");
            let x = p.position[i];
            let deep = (0..2).all(|k| x[k] > 2.2 * l0 && x[k] < [width, 0.1][k] - 2.2 * l0) && x[2] > 2.2 * l0 && x[2] < depth - 2.2 * l0;
            if p.kind[i] == Kind::Fluid && deep {
                interior += 1;
                assert_eq!(first_shell, 12, "particle {i}");
                assert!((n - kernel.n0).abs() < 1e-9 * kernel.n0, "particle {i}: {n} vs {}", kernel.n0);
            }
        }
        assert!(interior > 0);
        assert_wall_layers(p, l0, |x| (-x[0]).max(x[0] - width).max(-x[1]).max(x[1] - 0.1).max(-x[2]).max(0.0));
    }

    #[test]
    fn the_face_centred_cubic_packing_is_3d_only_without_inflow_or_periodic_axes() {
        let mut b = SceneBuilder::<2>::new(0.02, 4);
        b.face_centred_cubic_packing();
        b.add_water(Aabb::new(SVector::zeros(), SVector::from([0.1, 0.1])));
        assert!(b.build().unwrap_err().to_string().contains("3-D"));
        let mut b = SceneBuilder::<3>::new(0.02, 4);
        b.periodic(0, 0.0, 0.2);
        b.face_centred_cubic_packing();
        b.add_water(Aabb::new(SVector::zeros(), SVector::from([0.2, 0.1, 0.1])));
        assert!(b.build().unwrap_err().to_string().contains("periodic"));
    }

    #[test]
    fn the_hexagonal_packing_is_2d_only_and_takes_no_reservoir() {
        let mut b = SceneBuilder::<3>::new(0.02, 4);
        b.hexagonal_packing();
        b.add_water(Aabb::new(SVector::zeros(), SVector::from([0.1, 0.1, 0.1])));
        assert!(b.build().unwrap_err().to_string().contains("packing"));
        let mut b = SceneBuilder::<2>::new(0.02, 4);
        b.hexagonal_packing();
        b.add_reservoir(Aabb::new(SVector::zeros(), SVector::from([0.1, 0.2])), 0.1);
        assert!(b.build().unwrap_err().to_string().contains("inflow"));
    }

    /// Fitted to a periodic x-range: the lattice wraps onto itself (the last column is a from the
    /// first across the seam).
    #[test]
    fn a_periodic_hexagonal_lattice_fits_its_period() {
        let l0 = 0.01;
        let mut b = SceneBuilder::<2>::new(l0, 4);
        b.periodic(0, 0.0, 0.25);
        b.hexagonal_packing();
        b.add_water(Aabb::new(SVector::zeros(), SVector::from([0.25, 0.05])));
        let scene = b.build().unwrap();
        let Packing::Hexagonal { a, .. } = scene.packing else { panic!() };
        let columns = 0.25 / a;
        assert!((columns - columns.round()).abs() < 1e-9, "{columns} columns");
        let row: Vec<f64> =
            scene.particles.position.iter().filter(|x| (x[1] - scene.particles.position[0][1]).abs() < 1e-12).map(|x| x[0]).collect();
        assert_eq!(row.len() as f64, columns.round());
        let (first, last) = (row.iter().cloned().fold(f64::INFINITY, f64::min), row.iter().cloned().fold(f64::NEG_INFINITY, f64::max));
        assert!((first + 0.25 - last - a).abs() < 1e-12);
    }

    fn columns(scene: &Scene<2>, kind: Kind) -> Vec<f64> {
        let mut x: Vec<f64> =
            (0..scene.particles.len()).filter(|&i| scene.particles.kind[i] == kind).map(|i| scene.particles.position[i][0]).collect();
        x.sort_by(f64::total_cmp);
        x.dedup_by(|a, b| (*a - *b).abs() < 1e-12);
        x
    }

    /// A box holds the sites whose cells lie inside it: 0.281 m at l0 = 0.01 m is 28 columns (not
    /// 29, whose last would reach 0.29 m), and the box beside it, 0.281–0.892 m, holds 61 columns
    /// that start 1.1 spacings after the first box's last (the old fill put them 0.1 apart).
    #[test]
    fn a_box_holds_its_whole_cells_and_two_boxes_side_by_side_do_not_overlap() {
        let l0 = 0.01;
        let mut b = SceneBuilder::<2>::new(l0, 4);
        b.add_water(Aabb::new(SVector::from([0.0, 0.0]), SVector::from([0.281, 0.05])));
        let one = b.build().unwrap();
        assert_eq!(columns(&one, Kind::Fluid).len(), 28);
        assert_eq!(one.particles.len(), 28 * 5);
        assert!(one.particles.position.iter().all(|x| x[0] + 0.5 * l0 <= 0.281 && x[1] + 0.5 * l0 <= 0.05 + 1e-12));
        b.add_water(Aabb::new(SVector::from([0.281, 0.0]), SVector::from([0.892, 0.05])));
        let two = b.build().expect("no two particles closer than 0.75 l0");
        let x = columns(&two, Kind::Fluid);
        assert_eq!(x.len(), 28 + 61);
        assert!((x[27] - 0.275).abs() < 1e-12 && (x[28] - 0.286).abs() < 1e-12, "{} {}", x[27], x[28]);
        assert!((x[88] - 0.886).abs() < 1e-12);
        // a box of exactly k spacings holds k, whatever the rounding of its bounds
        let mut b = SceneBuilder::<2>::new(0.1, 1);
        b.add_water(Aabb::new(SVector::from([0.0, 0.0]), SVector::from([0.3, 0.7])));
        assert_eq!(b.build().unwrap().particles.len(), 3 * 7);
    }

    #[test]
    fn a_shape_thinner_than_a_spacing_is_refused_naming_it() {
        let l0 = 0.01;
        let mut b = SceneBuilder::<2>::new(l0, 4);
        b.add_tank(Aabb::new(SVector::from([0.0, 0.0]), SVector::from([0.3, 0.3])), true);
        b.add_water(Aabb::new(SVector::from([0.0, 0.0]), SVector::from([0.3, 0.1])));
        b.add_water(Aabb::new(SVector::from([0.1, 0.1]), SVector::from([0.105, 0.2])));
        b.add_solid(Aabb::new(SVector::from([0.2, 0.1]), SVector::from([0.25, 0.109])));
        match b.build() {
            Err(MpsError::InvalidParameter { name, value, allowed }) => {
                assert_eq!(name, "water box 2");
                assert_eq!(value, "0.005 m thick along axis 0");
                assert!(allowed.starts_with("at least one particle spacing (0.01 m) along every axis"), "{allowed}");
            }
            other => panic!("expected the thin box refused, got {other:?}"),
        }
        for (what, name) in [(0, "open tank 0"), (1, "tank 0"), (2, "solid box 0"), (3, "inflow box 0")] {
            let mut b = SceneBuilder::<2>::new(l0, 4);
            let thin = Aabb::new(SVector::from([0.0, 0.0]), SVector::from([0.3, 0.009]));
            match what {
                0 => b.add_tank(thin, true),
                1 => b.add_tank(thin, false),
                2 => b.add_solid(thin),
                _ => b.fill(thin, Kind::Inflow),
            };
            b.add_water(Aabb::new(SVector::from([0.0, 0.1]), SVector::from([0.1, 0.2])));
            let e = b.build().unwrap_err().to_string();
            assert!(e.starts_with(&format!("{name} = 0.009 m thick along axis 1 is not allowed")), "{e}");
        }
        // on the hexagonal lattice too
        let mut b = SceneBuilder::<2>::new(l0, 4);
        b.hexagonal_packing();
        b.add_water(Aabb::new(SVector::from([0.0, 0.0]), SVector::from([0.005, 0.1])));
        assert!(b.build().unwrap_err().to_string().starts_with("water box 0 = 0.005 m thick along axis 0"));
    }

    /// A tank's walls are `layers` cells outside its interior, which they cover: 28.1 spacings wide,
    /// the walls stand 29 cells apart, 4 layers each (the old fill gave the right wall 5 layers, the
    /// first overlapping the interior); 37.5 spacings high and open, the side walls reach the 38th
    /// cell and the top stays open (the old fill closed it with a row of wall particles).
    #[test]
    fn a_tanks_walls_cover_its_interior_with_whole_cells() {
        let l0 = 0.02;
        let mut b = SceneBuilder::<2>::new(l0, 4);
        b.add_tank(Aabb::new(SVector::from([0.0, 0.0]), SVector::from([28.1 * l0, 37.5 * l0])), true);
        b.add_water(Aabb::new(SVector::from([0.0, 0.0]), SVector::from([10.0 * l0, 10.0 * l0])));
        let scene = b.build().unwrap();
        let p = &scene.particles;
        let walls: Vec<_> = (0..p.len()).filter(|&i| p.kind[i] != Kind::Fluid).map(|i| (p.position[i], p.kind[i])).collect();
        // floor: 4 rows of 29 + 8 columns; side walls: 4 columns each, 38 cells high
        assert_eq!(walls.len(), 4 * (29 + 8) + 2 * 4 * 38);
        let top = walls.iter().map(|(x, _)| x[1]).fold(f64::NEG_INFINITY, f64::max);
        assert!((top - 37.5 * l0).abs() < 1e-12, "{top}");
        assert!(walls.iter().all(|(x, _)| x[1] < 0.0 || x[0] < 0.0 || x[0] > 29.0 * l0), "a wall particle inside the tank");
        let pressure_layer = walls.iter().filter(|(_, k)| *k == Kind::Wall).count();
        assert_eq!(pressure_layer, 29 + 2 + 2 * 38);
        let right = walls.iter().filter(|(x, _)| x[0] > 28.1 * l0 && x[1] > 0.0).map(|(x, _)| x[0]);
        assert!((right.fold(f64::INFINITY, f64::min) - 29.5 * l0).abs() < 1e-12);
        // the penetration check's slab of the right wall starts at the wall's cells
        assert!(scene.solids.iter().any(|s| (s.lo[0] - 29.0 * l0).abs() < 1e-12));
    }

    /// A solid box not a whole number of spacings holds its whole cells, the outer layer of them
    /// the pressure layer.
    #[test]
    fn a_solid_box_holds_whole_cells_with_its_outer_layer_in_the_pressure_equation() {
        let l0 = 0.01;
        let mut b = SceneBuilder::<2>::new(l0, 4);
        b.add_solid(Aabb::new(SVector::from([0.0, 0.0]), SVector::from([0.1, 0.0475])));
        b.add_water(Aabb::new(SVector::from([0.0, 0.0475]), SVector::from([0.1, 0.1])));
        let scene = b.build().unwrap();
        let p = &scene.particles;
        let kinds = |k: Kind| p.kind.iter().filter(|&&q| q == k).count();
        assert_eq!((kinds(Kind::Wall), kinds(Kind::Dummy), kinds(Kind::Fluid)), (10 + 10 + 2 + 2, 8 * 2, 10 * 5));
        // the sites of the outer layer (4 rows at y = 0.005 … 0.035: the top one is the 4th)
        let inner = |x: &SVector<f64, 2>| (0.01..=0.09).contains(&x[0]) && (0.01..=0.03).contains(&x[1]);
        assert!((0..p.len()).all(|i| p.kind[i] == Kind::Fluid || (p.kind[i] == Kind::Wall) != inner(&p.position[i])));
        assert!((scene.solids[0].hi[1] - 0.04).abs() < 1e-12);
    }
}
