//! A capsule: a closed chain of vertices (counter-clockwise), its stress-free shape
//! and its kinematic state. Element `e` joins vertex `e` to vertex `e + 1 (mod nv)`;
//! its centroid is the Lagrangian marker `e`.

use super::MembraneError;
use std::f64::consts::PI;

/// 2D vector helpers on `[f64; 2]`.
pub(crate) mod v2 {
    #[inline]
    pub fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
        [a[0] - b[0], a[1] - b[1]]
    }
    #[inline]
    pub fn add(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
        [a[0] + b[0], a[1] + b[1]]
    }
    #[inline]
    pub fn scale(a: [f64; 2], s: f64) -> [f64; 2] {
        [a[0] * s, a[1] * s]
    }
    #[inline]
    pub fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
        a[0] * b[0] + a[1] * b[1]
    }
    #[inline]
    pub fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
        a[0] * b[1] - a[1] * b[0]
    }
    #[inline]
    pub fn norm(a: [f64; 2]) -> f64 {
        dot(a, a).sqrt()
    }
    /// Rotation by +90 degrees: for a counter-clockwise chain, `perp(edge)` points inward.
    #[inline]
    pub fn perp(a: [f64; 2]) -> [f64; 2] {
        [-a[1], a[0]]
    }
    #[inline]
    pub fn add_to(acc: &mut [f64; 2], a: [f64; 2]) {
        acc[0] += a[0];
        acc[1] += a[1];
    }
}
use v2::*;

/// The stress-free reference of a capsule.
#[derive(Debug, Clone, PartialEq)]
pub struct RestShape {
    /// Rest length of each element.
    pub l0: Vec<f64>,
    /// Signed turning angle at each vertex in the stress-free shape.
    pub theta0: Vec<f64>,
    /// Enclosed area A0.
    pub area0: f64,
    /// Perimeter P0.
    pub perimeter0: f64,
}

/// One deformable capsule.
#[derive(Debug, Clone, PartialEq)]
pub struct Capsule {
    /// Vertex positions (counter-clockwise), lattice units.
    pub x: Vec<[f64; 2]>,
    /// Vertex velocities.
    pub v: Vec<[f64; 2]>,
    /// Positions one step back (Verlet eq. 13); `None` before the first step.
    pub x_prev: Option<Vec<[f64; 2]>>,
    /// Stress-free shape.
    pub rest: RestShape,
    /// Nominal radius R = r / 2 (r the paper's diameter).
    pub radius: f64,
    /// Mass of each vertex.
    pub vertex_mass: f64,
}

/// Default vertex count for a diameter, spacing about 1 dx: `round(pi r)`, at least 8.
pub fn default_nv(diameter: f64) -> usize {
    ((PI * diameter).round() as usize).max(8)
}

/// Points on a circle, vertex i at angle 2 pi i / nv (mirror-symmetric about the
/// horizontal line through the centre).
pub fn circle_points(center: [f64; 2], radius: f64, nv: usize) -> Vec<[f64; 2]> {
    (0..nv)
        .map(|i| {
            let a = 2.0 * PI * i as f64 / nv as f64;
            [center[0] + radius * a.cos(), center[1] + radius * a.sin()]
        })
        .collect()
}

impl Capsule {
    /// A stress-free circular capsule of diameter `diameter` (the paper's r) with `nv`
    /// vertices (`None`: [`default_nv`]), at rest, with mass
    /// `mass_ratio * rho0 * pi R^2` spread evenly.
    pub fn circle(
        center: [f64; 2],
        diameter: f64,
        nv: Option<usize>,
        mass_ratio: f64,
    ) -> Result<Self, MembraneError> {
        let nv = nv.unwrap_or_else(|| default_nv(diameter));
        let pts = circle_points(center, diameter / 2.0, nv);
        Self::from_shapes(&pts, pts.clone(), diameter / 2.0, mass_ratio)
    }

    /// A capsule whose stress-free shape is the circle of [`Capsule::circle`] but which
    /// starts as an ellipse of the same area, semi-axes `R sqrt(aspect)` along x and
    /// `R / sqrt(aspect)` along y (vertex i at the same parametric angle).
    pub fn ellipse(
        center: [f64; 2],
        diameter: f64,
        nv: Option<usize>,
        mass_ratio: f64,
        aspect: f64,
    ) -> Result<Self, MembraneError> {
        let nv = nv.unwrap_or_else(|| default_nv(diameter));
        let r = diameter / 2.0;
        let rest = circle_points(center, r, nv);
        let s = aspect.sqrt();
        let cur = rest
            .iter()
            .map(|p| {
                [
                    center[0] + (p[0] - center[0]) * s,
                    center[1] + (p[1] - center[1]) / s,
                ]
            })
            .collect();
        Self::from_shapes(&rest, cur, r, mass_ratio)
    }

    /// A capsule from its stress-free vertex positions and current ones (same count,
    /// both counter-clockwise, at least 3 vertices), at rest.
    pub fn from_shapes(
        rest: &[[f64; 2]],
        current: Vec<[f64; 2]>,
        radius: f64,
        mass_ratio: f64,
    ) -> Result<Self, MembraneError> {
        let nv = rest.len();
        if nv < 3 || current.len() != nv {
            return Err(MembraneError::BadShape(format!(
                "need at least 3 vertices and matching counts (rest {nv}, current {})",
                current.len()
            )));
        }
        let area0 = polygon_area(rest);
        if area0 <= 0.0 {
            return Err(MembraneError::BadShape(
                "stress-free shape must be counter-clockwise with positive area".into(),
            ));
        }
        let l0 = edge_lengths(rest);
        let theta0 = turning_angles(rest);
        let perimeter0 = l0.iter().sum();
        Ok(Self {
            v: vec![[0.0; 2]; nv],
            x: current,
            x_prev: None,
            rest: RestShape {
                l0,
                theta0,
                area0,
                perimeter0,
            },
            radius,
            vertex_mass: mass_ratio * PI * radius * radius / nv as f64,
        })
    }

    /// Number of vertices (= elements = markers).
    pub fn nv(&self) -> usize {
        self.x.len()
    }

    /// Enclosed area (Green's theorem).
    pub fn area(&self) -> f64 {
        polygon_area(&self.x)
    }

    /// Perimeter.
    pub fn perimeter(&self) -> f64 {
        edge_lengths(&self.x).iter().sum()
    }

    /// Element centroids (the Lagrangian markers).
    pub fn markers(&self) -> Vec<[f64; 2]> {
        self.elements()
            .map(|(a, b)| scale(add(a, b), 0.5))
            .collect()
    }

    /// Outward unit normal and length of each element.
    pub fn element_normals(&self) -> Vec<([f64; 2], f64)> {
        self.elements()
            .map(|(a, b)| {
                let d = sub(b, a);
                let l = norm(d);
                (scale(perp(d), -1.0 / l), l)
            })
            .collect()
    }

    /// Each element's two vertices, in order (the last element closes the chain).
    fn elements(&self) -> impl Iterator<Item = ([f64; 2], [f64; 2])> + '_ {
        self.x
            .iter()
            .copied()
            .zip(self.x.iter().skip(1).chain(self.x.first()).copied())
    }

    /// Hydrodynamic probe points: each marker moved `distance` along its outward normal.
    pub fn probe_points(&self, distance: f64) -> Vec<[f64; 2]> {
        Self::probe_points_from(&self.markers(), &self.element_normals(), distance).collect()
    }

    /// [`Capsule::probe_points`] from the capsule's [`markers`](Capsule::markers) and
    /// [`element_normals`](Capsule::element_normals), computed once for all of a
    /// step's probe sets.
    pub fn probe_points_from<'a>(
        markers: &'a [[f64; 2]],
        normals: &'a [([f64; 2], f64)],
        distance: f64,
    ) -> impl Iterator<Item = [f64; 2]> + 'a {
        markers
            .iter()
            .zip(normals)
            .map(move |(m, (n, _))| add(*m, scale(*n, distance)))
    }

    /// Outward unit normal at each vertex (normalised sum of the adjacent elements'
    /// unit outward normals).
    pub fn vertex_normals(&self) -> Vec<[f64; 2]> {
        let en = self.element_normals();
        let n = self.nv();
        (0..n)
            .map(|v| {
                let s = add(en[super::prev(v, n)].0, en[v].0);
                let l = norm(s);
                if l > 0.0 {
                    scale(s, 1.0 / l)
                } else {
                    en[v].0
                }
            })
            .collect()
    }

    /// Axis-aligned bounding box `[xmin, ymin, xmax, ymax]` of the vertices.
    pub fn bbox(&self) -> [f64; 4] {
        let mut b = [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ];
        for p in &self.x {
            b[0] = b[0].min(p[0]);
            b[1] = b[1].min(p[1]);
            b[2] = b[2].max(p[0]);
            b[3] = b[3].max(p[1]);
        }
        b
    }

    /// Move every vertex (and the Verlet history) by `d`: for wrapping a capsule across
    /// a periodic edge, which leaves the mechanics unchanged.
    pub fn translate(&mut self, d: [f64; 2]) {
        for p in self.x.iter_mut() {
            add_to(p, d);
        }
        if let Some(xp) = self.x_prev.as_mut() {
            for p in xp.iter_mut() {
                add_to(p, d);
            }
        }
    }
}

/// Signed polygon area, positive counter-clockwise: `A = 1/2 sum x_i cross x_{i+1}`.
pub fn polygon_area(x: &[[f64; 2]]) -> f64 {
    let n = x.len();
    // Relative to the first vertex, to keep round-off independent of the position.
    let o = x[0];
    let mut a = 0.0;
    for i in 1..n.saturating_sub(1) {
        a += cross(sub(x[i], o), sub(x[i + 1], o));
    }
    0.5 * a
}

/// Element lengths |x_{e+1} - x_e|.
pub fn edge_lengths(x: &[[f64; 2]]) -> Vec<f64> {
    let n = x.len();
    (0..n)
        .map(|e| norm(sub(x[super::next(e, n)], x[e])))
        .collect()
}

/// Signed turning angle at each vertex: the angle from the incoming edge
/// `x_v - x_{v-1}` to the outgoing edge `x_{v+1} - x_v`, in (-pi, pi]; positive
/// where a counter-clockwise chain is convex (2 pi / nv on a regular polygon).
pub fn turning_angles(x: &[[f64; 2]]) -> Vec<f64> {
    let n = x.len();
    (0..n)
        .map(|v| {
            let a = sub(x[v], x[super::prev(v, n)]);
            let b = sub(x[super::next(v, n)], x[v]);
            cross(a, b).atan2(dot(a, b))
        })
        .collect()
}
