//! A validated description of what to simulate: particles, domain, solids, and what the scene contains.

use crate::boundaries::open::{Inflow, InflowBuffer, Outflow, Reservoir};
use crate::domain::{Aabb, Domain};
use crate::effects::porous::{Medium, PorousZone, ZoneShape};
use crate::error::{MpsError, Result};
use crate::neighbors::NeighborList;
use crate::particles::{Kind, Particles};
use nalgebra::SVector;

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
}

impl<const D: usize> Scene<D> {
    /// Checks the spacing, that every position is finite and inside the domain (along bounded axes),
    /// and that no two particles are closer than 0.75 spacings (shapes on one lattice are a spacing
    /// apart; overlapping shapes on offset lattices come as close as 0.71).
    pub fn validate(&self) -> Result<()> {
        if !(self.spacing.is_finite() && self.spacing > 0.0) {
            return Err(MpsError::invalid("spacing", self.spacing, "a finite spacing > 0 m"));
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
                return Err(MpsError::invalid(format!("domain axis {k}"), format!("[{lo}, {hi}]"), "finite bounds with hi > lo and a finite length"));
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
            if let Some(k) = (0..D).find(|&k| !self.domain.periodic[k] && (x[k] < self.domain.bounds.lo[k] || x[k] > self.domain.bounds.hi[k])) {
                return Err(MpsError::invalid(
                    format!("positions[{i}]"),
                    format!("{:?}", x.as_slice()),
                    format!("inside the domain: axis {k} in [{}, {}]", self.domain.bounds.lo[k], self.domain.bounds.hi[k]),
                ));
            }
            if self.domain.periodic.iter().enumerate().any(|(k, &per)| per && (x[k] < self.domain.bounds.lo[k] || x[k] >= self.domain.bounds.hi[k])) {
                return Err(MpsError::invalid(format!("positions[{i}]"), format!("{:?}", x.as_slice()), "inside [lo, hi) along periodic axes"));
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
            Some(Inflow::Reservoir(r)) => {
                if !(r.level > r.region.lo[D - 1] && r.level <= r.region.hi[D - 1] && r.level.is_finite()) {
                    return Err(MpsError::invalid("reservoir level", r.level, "a level inside the reservoir's box"));
                }
            }
            Some(Inflow::Buffer(b)) => {
                if b.axis >= D - 1 || b.side.abs() != 1.0 || !b.face.is_finite() {
                    return Err(MpsError::invalid("inflow", format!("axis {}, side {}", b.axis, b.side), format!("a horizontal axis below {} and a side of +1 or -1", D - 1)));
                }
                if !(b.length.is_finite() && b.length >= 2.0 * self.spacing) {
                    return Err(MpsError::invalid("inflow length", b.length, "a buffer at least 2 spacings thick (it should cover the largest effective radius)"));
                }
                if !b.level.is_finite() {
                    return Err(MpsError::invalid("inflow level", b.level, "a finite height in metres"));
                }
                if b.speed.is_some_and(|v| !v.is_finite()) {
                    return Err(MpsError::invalid("inflow speed", format!("{:?}", b.speed), "a finite speed in m/s, or none (extrapolated)"));
                }
                if p.count(Kind::Inflow) == 0 {
                    return Err(MpsError::invalid("inflow", "no inflow particles", "a buffer region that holds at least one particle"));
                }
            }
            None => {}
        }
        if let Some(f) = &self.outflow {
            if f.axis >= D || f.side.abs() != 1.0 || !f.position.is_finite() {
                return Err(MpsError::invalid("outflow", format!("axis {}, side {}", f.axis, f.side), format!("an axis below {D} and a side of +1 or -1")));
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

/// Builds scenes from boxes on a lattice of spacing l0: each particle stands for the cube of side
/// l0 around it, so a box `[lo, hi]` of water holds particles at `lo + (k + ½) l0`.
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
        }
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

    /// Lattice points `lo + (k + ½) l0` filling `b`.
    fn lattice(&self, b: &Aabb<D>) -> Vec<SVector<f64, D>> {
        let l0 = self.spacing;
        let counts: Vec<usize> = (0..D).map(|k| ((b.hi[k] - b.lo[k]) / l0 - 1e-9).ceil().max(0.0) as usize).collect();
        let total: usize = counts.iter().product();
        let mut out = Vec::with_capacity(total);
        for flat in 0..total {
            let mut rest = flat;
            let mut x = SVector::zeros();
            for k in 0..D {
                x[k] = b.lo[k] + ((rest % counts[k]) as f64 + 0.5) * l0;
                rest /= counts[k];
            }
            out.push(x);
        }
        out
    }

    /// Fills a box with water.
    pub fn add_water(&mut self, b: Aabb<D>) -> &mut Self {
        self.fill(b, Kind::Fluid)
    }

    /// Fills a box with particles of one kind on the lattice.
    pub fn fill(&mut self, b: Aabb<D>, kind: Kind) -> &mut Self {
        for x in self.lattice(&b) {
            self.particles.push(x, kind);
        }
        self
    }

    /// Fills a box with wall particles: the outer layer (along bounded axes) takes part in the
    /// pressure equation, the inner ones are dummies.
    pub fn add_solid(&mut self, b: Aabb<D>) -> &mut Self {
        let l0 = self.spacing;
        for x in self.lattice(&b) {
            let depth = (0..D)
                .filter(|&k| self.periodic[k].is_none())
                .map(|k| (x[k] - b.lo[k]).min(b.hi[k] - x[k]))
                .fold(f64::INFINITY, f64::min);
            let kind = if depth < l0 { Kind::Wall } else { Kind::Dummy };
            self.particles.push(x, kind);
        }
        self.solids.push(b);
        self
    }

    /// Walls of `layers` layers around the box `interior` (open at the top when `open_top`; the last
    /// axis is vertical). The layer touching the interior is the pressure layer. Periodic axes get
    /// no walls.
    pub fn add_tank(&mut self, interior: Aabb<D>, open_top: bool) -> &mut Self {
        let l0 = self.spacing;
        let thick = self.layers as f64 * l0;
        let mut outer = interior;
        for k in 0..D {
            if self.periodic[k].is_none() {
                outer.lo[k] -= thick;
                outer.hi[k] += thick;
            }
        }
        if open_top {
            outer.hi[D - 1] = interior.hi[D - 1];
        }
        for x in self.lattice(&outer) {
            let outside = (0..D).map(|k| (interior.lo[k] - x[k]).max(x[k] - interior.hi[k]).max(0.0)).fold(0.0, f64::max);
            if outside == 0.0 {
                continue;
            }
            let kind = if outside < l0 { Kind::Wall } else { Kind::Dummy };
            self.particles.push(x, kind);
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
                    slab.hi[k] = interior.lo[k];
                } else {
                    slab.lo[k] = interior.hi[k];
                }
                self.solids.push(slab);
            }
        }
        self
    }

    /// The scene (validated).
    pub fn build(&self) -> Result<Scene<D>> {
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
        };
        scene.validate()?;
        Ok(scene)
    }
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
