//! Membrane forces on the vertices (paper eqs. 6-11) and the energies they derive from.
//!
//! Every internal force here except repulsion is the exact negative gradient of an
//! energy (tested by finite differences):
//! - stretch (eq. 6): `E_s = sum_e k_s/2 (l_e - l0_e)^2`;
//! - bending ([`BendingForm::Gradient`]): `E_b = sum_v k_b/2 (theta_v - theta0_v)^2`,
//!   theta_v the signed turning angle at vertex v, theta0_v its stress-free value
//!   (`2 pi / nv` for a circle). With `J` the +90 degree rotation and
//!   `e_l = x_v - x_{v-1}`, `e_r = x_{v+1} - x_v`, `c = k_b (theta_v - theta0_v)`:
//!   `F_{v-1} = -c J e_l/|e_l|^2`, `F_v = c (J e_l/|e_l|^2 + J e_r/|e_r|^2)`,
//!   `F_{v+1} = -c J e_r/|e_r|^2`. Same directions and signs as eq. 8 (a vertex bent
//!   more than at rest is pushed inward, its neighbours outward), magnitudes about
//!   twice eq. 8's at unit spacing; eq. 8 as printed is [`BendingForm::Paper`];
//! - area (eq. 10): `F_e = -k_a (1 - A/A0) p_ref n_in,e l_e`, half to each vertex, is
//!   exactly `-grad E_a` with `E_a = k_a p_ref A0/2 (1 - A/A0)^2`.
//!
//! Repulsion (eq. 9) acts along the vertex's own inward normal, as the paper says, so
//! it has no potential. Kept well-behaved by (i) shifting it to vanish continuously at
//! the cutoff and (ii) evaluating the d^-5/2 law no closer than half a spacing:
//! `|F| = s/(8 sqrt 2) (dx^1/2 max(d, dx/2)^-5/2 - dx^1/2 d_c^-5/2)` for d < d_c.

use super::capsule::{edge_lengths, turning_angles, v2::*, Capsule};
use super::params::{BendingForm, MembraneParams};
use crate::ib::Probe;
use crate::lattice::units::Units;

/// Add the stretching forces (eq. 6) of `c` to `f`.
pub fn add_stretch(c: &Capsule, k_s: f64, f: &mut [[f64; 2]]) {
    let n = c.nv();
    for e in 0..n {
        let (a, b) = (e, super::next(e, n));
        let d = sub(c.x[b], c.x[a]);
        let l = norm(d);
        // F_a = -k_s (l - l0) (x_a - x_b)/l = +k_s (l - l0) d / l
        let g = scale(d, k_s * (l - c.rest.l0[e]) / l);
        add_to(&mut f[a], g);
        add_to(&mut f[b], scale(g, -1.0));
    }
}

/// Stretching energy `sum k_s/2 (l - l0)^2`.
pub fn stretch_energy(c: &Capsule, k_s: f64) -> f64 {
    edge_lengths(&c.x)
        .iter()
        .zip(&c.rest.l0)
        .map(|(l, l0)| 0.5 * k_s * (l - l0) * (l - l0))
        .sum()
}

/// Add the bending forces of `c` with bending constant `k_b` to `f`.
pub fn add_bending(c: &Capsule, k_b: f64, form: BendingForm, f: &mut [[f64; 2]]) {
    let n = c.nv();
    let theta = turning_angles(&c.x);
    let normals = match form {
        BendingForm::Paper => Some(c.vertex_normals()),
        BendingForm::Gradient => None,
    };
    for v in 0..n {
        let (l, r) = (super::prev(v, n), super::next(v, n));
        let k = k_b * (theta[v] - c.rest.theta0[v]);
        let el = sub(c.x[v], c.x[l]);
        let er = sub(c.x[r], c.x[v]);
        match &normals {
            None => {
                let gl = scale(perp(el), k / dot(el, el));
                let gr = scale(perp(er), k / dot(er, er));
                add_to(&mut f[l], scale(gl, -1.0));
                add_to(&mut f[v], add(gl, gr));
                add_to(&mut f[r], scale(gr, -1.0));
            }
            Some(nv) => {
                let (ll, lr) = (norm(el), norm(er));
                let nn = nv[v];
                add_to(&mut f[l], scale(nn, k * ll / (ll + lr)));
                add_to(&mut f[v], scale(nn, -k));
                add_to(&mut f[r], scale(nn, k * lr / (ll + lr)));
            }
        }
    }
}

/// Bending energy `sum k_b/2 (theta - theta0)^2` (the energy of [`BendingForm::Gradient`]).
pub fn bending_energy(c: &Capsule, k_b: f64) -> f64 {
    turning_angles(&c.x)
        .iter()
        .zip(&c.rest.theta0)
        .map(|(t, t0)| 0.5 * k_b * (t - t0) * (t - t0))
        .sum()
}

/// Add the area-penalty forces (eq. 10) to `f`.
pub fn add_area(c: &Capsule, k_a: f64, p_ref: f64, f: &mut [[f64; 2]]) {
    let n = c.nv();
    let g = -k_a * (1.0 - c.area() / c.rest.area0) * p_ref;
    for e in 0..n {
        let (a, b) = (e, super::next(e, n));
        // n_in l = J (x_b - x_a) for a counter-clockwise chain
        let fe = scale(perp(sub(c.x[b], c.x[a])), g * 0.5);
        add_to(&mut f[a], fe);
        add_to(&mut f[b], fe);
    }
}

/// Area energy `k_a p_ref A0/2 (1 - A/A0)^2`.
pub fn area_energy(c: &Capsule, k_a: f64, p_ref: f64) -> f64 {
    let s = 1.0 - c.area() / c.rest.area0;
    0.5 * k_a * p_ref * c.rest.area0 * s * s
}

/// Magnitude of the repulsion (eq. 9, shifted and capped, see the module docs) at
/// distance `d`; zero at and beyond `cutoff`.
pub fn repulsion_magnitude(d: f64, strength: f64, cutoff: f64) -> f64 {
    if d >= cutoff {
        return 0.0;
    }
    let law = |r: f64| r.powf(-2.5);
    strength / (8.0 * std::f64::consts::SQRT_2) * (law(d.max(0.5)) - law(cutoff))
}

/// Add the repulsion between vertices of different capsules (eq. 9) to `f`
/// (`f[k]` belongs to `caps[k]`). Pairs are visited in a fixed order.
pub fn add_repulsion(caps: &[Capsule], strength: f64, cutoff: f64, f: &mut [Vec<[f64; 2]>]) {
    if strength == 0.0 || caps.len() < 2 {
        return;
    }
    let boxes: Vec<[f64; 4]> = caps.iter().map(|c| c.bbox()).collect();
    // a capsule's normals only once a pair of it is near (apart, as capsules mostly
    // are, the pass is the boxes alone)
    let mut normals: Vec<Option<Vec<[f64; 2]>>> = vec![None; caps.len()];
    for a in 0..caps.len() {
        for b in a + 1..caps.len() {
            let (ba, bb) = (boxes[a], boxes[b]);
            if ba[0] > bb[2] + cutoff
                || bb[0] > ba[2] + cutoff
                || ba[1] > bb[3] + cutoff
                || bb[1] > ba[3] + cutoff
            {
                continue;
            }
            for k in [a, b] {
                if normals[k].is_none() {
                    normals[k] = Some(caps[k].vertex_normals());
                }
            }
            let (na, nb) = (
                normals[a].as_deref().unwrap_or_default(),
                normals[b].as_deref().unwrap_or_default(),
            );
            for i in 0..caps[a].nv() {
                for j in 0..caps[b].nv() {
                    let d = norm(sub(caps[a].x[i], caps[b].x[j]));
                    let m = repulsion_magnitude(d, strength, cutoff);
                    // != rather than >: m is never negative, and a NaN must reach the
                    // forces instead of being dropped
                    if m != 0.0 {
                        // along each vertex's own inward normal (-outward)
                        add_to(&mut f[a][i], scale(na[i], -m));
                        add_to(&mut f[b][j], scale(nb[j], -m));
                    }
                }
            }
        }
    }
}

/// All internal forces (stretch, bending, area, repulsion) on every vertex of every
/// capsule; terms whose constant is zero are skipped.
pub fn internal_forces(caps: &[Capsule], p: &MembraneParams) -> Vec<Vec<[f64; 2]>> {
    let mut f: Vec<Vec<[f64; 2]>> = caps.iter().map(|c| vec![[0.0; 2]; c.nv()]).collect();
    for (c, fc) in caps.iter().zip(f.iter_mut()) {
        if p.k_s != 0.0 {
            add_stretch(c, p.k_s, fc);
        }
        let k_b = p.k_b(c.radius);
        if k_b != 0.0 {
            add_bending(c, k_b, p.bending, fc);
        }
        if p.k_a != 0.0 {
            add_area(c, p.k_a, p.p_ref(), fc);
        }
    }
    add_repulsion(caps, p.repulsion_strength, p.repulsion_cutoff, &mut f);
    f
}

/// Hydrodynamic force on each element from its probe (eq. 11):
/// `F_e = (-(p - p0) n + sigma . n) l`, `p - p0 = cs^2 drho`, `sigma` the viscous
/// stress of [`Probe::stress`], `n` the outward unit normal, `l` the length.
pub fn element_hydro_forces(c: &Capsule, probes: &[Probe]) -> Vec<[f64; 2]> {
    hydro_forces(&c.element_normals(), probes)
}

/// [`element_hydro_forces`] with the capsule's element normals and lengths given
/// ([`Capsule::element_normals`], computed once for all probe sets).
fn hydro_forces(normals: &[([f64; 2], f64)], probes: &[Probe]) -> Vec<[f64; 2]> {
    normals
        .iter()
        .zip(probes)
        .map(|((n, l), pr)| {
            let p = Units::pressure_shifted(pr.drho);
            let [sxx, sxy, syy] = pr.stress;
            [
                (-p * n[0] + sxx * n[0] + sxy * n[1]) * l,
                (-p * n[1] + sxy * n[0] + syy * n[1]) * l,
            ]
        })
        .collect()
}

/// Element loads from several probe sets: `sum_k w_k F_e(probes_k)` with the
/// element forces of [`element_hydro_forces`] and `sets[k]` read at the k-th entry
/// `(distance, w_k)` of `weights` (see [`crate::membrane::Traction::probes`]).
pub fn element_loads(c: &Capsule, weights: &[(f64, f64)], sets: &[&[Probe]]) -> Vec<[f64; 2]> {
    let mut fe = vec![[0.0; 2]; c.nv()];
    let normals = c.element_normals();
    for (&(_, w), probes) in weights.iter().zip(sets) {
        for (a, b) in fe.iter_mut().zip(hydro_forces(&normals, probes)) {
            a[0] += w * b[0];
            a[1] += w * b[1];
        }
    }
    fe
}

/// Add the element hydrodynamic forces to the vertices, half to each end.
pub fn add_element_forces_to_vertices(fe: &[[f64; 2]], f: &mut [[f64; 2]]) {
    let n = f.len();
    for (e, g) in fe.iter().enumerate() {
        let h = scale(*g, 0.5);
        add_to(&mut f[e], h);
        add_to(&mut f[super::next(e, n)], h);
    }
}
