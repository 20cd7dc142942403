//! Membrane mechanics without fluid: forces are minus the gradients of their
//! energies, internal forces carry no net force or torque, relaxation to the circle,
//! repulsion, invariant checks and diagnostics.

use capflow::membrane::capsule::circle_points;
use capflow::membrane::forces::*;
use capflow::membrane::invariants::{check, self_intersection};
use capflow::membrane::verlet::free_step;
use capflow::membrane::{diagnose, BendingForm, Capsule, Invariant, MembraneError, MembraneParams};
use rand::{Rng, SeedableRng};

/// A circle of diameter 12 (nv = 38) with every vertex jiggled by up to 0.2 dx.
fn perturbed() -> Capsule {
    let mut c = Capsule::circle([20.0, 15.0], 12.0, None, 1.0).unwrap();
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    for p in c.x.iter_mut() {
        p[0] += rng.gen_range(-0.2..0.2);
        p[1] += rng.gen_range(-0.2..0.2);
    }
    c
}

/// Max |F + grad E| over all coordinates, by central differences, relative to max |F|.
#[allow(clippy::needless_range_loop)]
fn gradient_error(
    c: &Capsule,
    force: impl Fn(&Capsule) -> Vec<[f64; 2]>,
    energy: impl Fn(&Capsule) -> f64,
) -> f64 {
    let f = force(c);
    let h = 1e-6;
    let mut err: f64 = 0.0;
    let mut fmax: f64 = 0.0;
    for v in 0..c.nv() {
        for k in 0..2 {
            let mut a = c.clone();
            a.x[v][k] += h;
            let mut b = c.clone();
            b.x[v][k] -= h;
            let g = (energy(&a) - energy(&b)) / (2.0 * h);
            err = err.max((f[v][k] + g).abs());
            fmax = fmax.max(f[v][k].abs());
        }
    }
    assert!(fmax > 0.0);
    err / fmax
}

#[test]
fn stretch_bending_and_area_forces_are_minus_energy_gradients() {
    let c = perturbed();
    let (ks, kb, ka, pref) = (0.03, 0.4, 1.0, 0.02);
    let e = gradient_error(
        &c,
        |c| {
            let mut f = vec![[0.0; 2]; c.nv()];
            add_stretch(c, ks, &mut f);
            f
        },
        |c| stretch_energy(c, ks),
    );
    assert!(e < 1e-7, "stretch: relative gradient error {e}");
    let e = gradient_error(
        &c,
        |c| {
            let mut f = vec![[0.0; 2]; c.nv()];
            add_bending(c, kb, BendingForm::Gradient, &mut f);
            f
        },
        |c| bending_energy(c, kb),
    );
    assert!(e < 1e-6, "bending: relative gradient error {e}");
    let e = gradient_error(
        &c,
        |c| {
            let mut f = vec![[0.0; 2]; c.nv()];
            add_area(c, ka, pref, &mut f);
            f
        },
        |c| area_energy(c, ka, pref),
    );
    assert!(e < 1e-6, "area: relative gradient error {e}");
}

fn net(c: &Capsule, f: &[[f64; 2]]) -> ([f64; 2], f64) {
    let mut s = [0.0; 2];
    let mut t = 0.0;
    for (x, g) in c.x.iter().zip(f) {
        s[0] += g[0];
        s[1] += g[1];
        t += x[0] * g[1] - x[1] * g[0];
    }
    (s, t)
}

#[test]
fn internal_forces_have_zero_net_force_and_torque() {
    let c = perturbed();
    let p = MembraneParams {
        k_s: 0.05,
        ..MembraneParams::default()
    };
    let f = internal_forces(std::slice::from_ref(&c), &p).remove(0);
    let fmax = f
        .iter()
        .map(|g| g[0].abs().max(g[1].abs()))
        .fold(0.0, f64::max);
    let (s, t) = net(&c, &f);
    assert!(s[0].abs() < 1e-14 && s[1].abs() < 1e-14, "net force {s:?}");
    // torque about the origin (capsule at ~ (20, 15)): round-off scale is 20 * fmax * eps * nv
    assert!(
        t.abs() < 1e-12 * fmax * 20.0,
        "net torque {t} (fmax {fmax})"
    );
    // each term separately
    for term in 0..3 {
        let mut g = vec![[0.0; 2]; c.nv()];
        match term {
            0 => add_stretch(&c, 0.05, &mut g),
            1 => add_bending(&c, 0.3, BendingForm::Gradient, &mut g),
            _ => add_area(&c, 1.0, 0.05, &mut g),
        }
        let (s, t) = net(&c, &g);
        assert!(
            s[0].abs() < 1e-14 && s[1].abs() < 1e-14,
            "term {term}: {s:?}"
        );
        assert!(t.abs() < 1e-11, "term {term}: torque {t}");
    }
    // eq. 8 as printed: zero net force (not torque-free in general)
    let mut g = vec![[0.0; 2]; c.nv()];
    add_bending(&c, 0.3, BendingForm::Paper, &mut g);
    let (s, t) = net(&c, &g);
    assert!(
        s[0].abs() < 1e-14 && s[1].abs() < 1e-14,
        "paper bending: {s:?}"
    );
    eprintln!("paper-form bending torque on the perturbed capsule: {t:.3e}");
}

#[test]
fn stress_free_circle_has_zero_internal_force() {
    let c = Capsule::circle([5.0, 5.0], 10.0, None, 1.0).unwrap();
    assert_eq!(c.nv(), 31);
    let f = internal_forces(std::slice::from_ref(&c), &MembraneParams::default()).remove(0);
    assert!(f.iter().all(|g| g[0].abs() < 1e-15 && g[1].abs() < 1e-15));
    let d = diagnose(&c);
    assert!(d.taylor.abs() < 1e-12 && (d.area_ratio - 1.0).abs() < 1e-15 && d.stretch == 0.0);
}

#[test]
fn elliptic_membrane_relaxes_to_the_circle_keeping_its_area() {
    for form in [BendingForm::Gradient, BendingForm::Paper] {
        let mut caps = vec![Capsule::ellipse([0.0, 0.0], 16.0, None, 1.0, 1.5).unwrap()];
        let p = MembraneParams {
            k_s: 0.05,
            bending: form,
            ..MembraneParams::default()
        };
        let d0 = diagnose(&caps[0]);
        assert!(
            (d0.taylor
                - (1.5f64.sqrt() - 1.0 / 1.5f64.sqrt()) / (1.5f64.sqrt() + 1.0 / 1.5f64.sqrt()))
            .abs()
                < 1e-3
        );
        let mut steps = 0;
        while steps < 20_000 {
            free_step(&mut caps, &p, None, 0.05, 1.0);
            steps += 1;
            if steps % 100 == 0 && diagnose(&caps[0]).taylor < 1e-4 {
                break;
            }
        }
        let d = diagnose(&caps[0]);
        eprintln!(
            "{form:?}: D {:.2e} -> {:.2e} after {steps} steps, A/A0 {:.5}, stretch {:.2e}",
            d0.taylor, d.taylor, d.area_ratio, d.stretch
        );
        assert!(d.taylor < 1e-3, "{form:?}: not round: D = {}", d.taylor);
        assert!(
            (d.area_ratio - 1.0).abs() < 0.01,
            "{form:?}: area {}",
            d.area_ratio
        );
        assert!(
            d.centre[0].abs() < 1e-9 && d.centre[1].abs() < 1e-9,
            "{form:?}: drift {:?}",
            d.centre
        );
    }
}

/// Closest vertex distance over a run of two capsules pushed toward each other.
fn push_together(p: &MembraneParams, push: f64, steps: usize) -> (f64, [f64; 2]) {
    let r = 10.0;
    let mut caps = vec![
        Capsule::circle([0.0, 0.0], r, None, 1.0).unwrap(),
        Capsule::circle([r + 1.8, 0.3], r, None, 1.0).unwrap(),
    ];
    let ext: Vec<Vec<[f64; 2]>> = vec![
        vec![[push, 0.0]; caps[0].nv()],
        vec![[-push, 0.0]; caps[1].nv()],
    ];
    let mut dmin = f64::INFINITY;
    for _ in 0..steps {
        free_step(&mut caps, p, Some(&ext), 0.01, 1.0);
        for a in &caps[0].x {
            for b in &caps[1].x {
                dmin = dmin.min(((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt());
            }
        }
    }
    (dmin, diagnose(&caps[1]).velocity)
}

#[test]
fn repulsion_keeps_pushed_capsules_a_spacing_apart() {
    // Two capsules 1.8 dx apart, each pushed toward the other by a uniform force on
    // every vertex (total 31 * 5e-7 = 1.6e-5 per capsule); the repulsion at the
    // paper's strength must hold them off. Without it they overlap.
    let p = MembraneParams {
        k_s: 0.01,
        ..MembraneParams::default()
    };
    let (dmin, vel) = push_together(&p, 5e-7, 60_000);
    eprintln!("closest vertex approach {dmin:.4} dx; final velocity {vel:?}");
    assert!(dmin >= 1.0, "vertices came {dmin} dx close");
    assert!(vel[0].abs() < 1e-6, "still moving: {vel:?}");
    let off = MembraneParams {
        repulsion_strength: 0.0,
        ..p
    };
    let (dmin_off, _) = push_together(&off, 5e-7, 60_000);
    eprintln!("without repulsion: closest approach {dmin_off:.4} dx");
    assert!(dmin_off < 0.5);
}

#[test]
fn repulsion_is_zero_beyond_the_cutoff_and_continuous_at_it() {
    assert_eq!(repulsion_magnitude(2.0, 1e-4, 2.0), 0.0);
    assert!(repulsion_magnitude(2.0 - 1e-9, 1e-4, 2.0) < 1e-12);
    let at1 = repulsion_magnitude(1.0, 1e-4, 2.0);
    let want = 1e-4 / (8.0 * 2f64.sqrt()) * (1.0 - 2f64.powf(-2.5));
    assert!((at1 - want).abs() < 1e-18);
    // capped below half a spacing
    assert_eq!(
        repulsion_magnitude(0.1, 1e-4, 2.0),
        repulsion_magnitude(0.5, 1e-4, 2.0)
    );
}

#[test]
fn self_intersection_detector_catches_a_figure_eight() {
    let n = 40;
    let eight: Vec<[f64; 2]> = (0..n)
        .map(|i| {
            let t = 2.0 * std::f64::consts::PI * i as f64 / n as f64;
            [10.0 * t.sin(), 5.0 * (2.0 * t).sin()]
        })
        .collect();
    let hit = self_intersection(&eight);
    assert!(hit.is_some(), "figure-eight not detected");
    assert!(self_intersection(&circle_points([0.0, 0.0], 8.0, 50)).is_none());
    // as a typed error naming capsule and invariant
    let rest = circle_points([0.0, 0.0], 8.0, n);
    let c = Capsule::from_shapes(&rest, eight, 8.0, 1.0).unwrap();
    let err = check(&c, 3, None, 0.5, 10.0, true).unwrap_err();
    assert_eq!(err.invariant(), Some((3, Invariant::SelfIntersection)));
    // messages number capsules from 1, as capsules.csv does
    assert!(err.to_string().contains("capsule 4") && err.to_string().contains("self_intersection"));
}

#[test]
fn step_displacement_and_area_checks_name_capsule_and_invariant() {
    let c = Capsule::circle([0.0, 0.0], 10.0, None, 1.0).unwrap();
    let mut moved = c.x.clone();
    moved[4][0] += 0.6;
    let err = check(&c, 1, Some(&moved), 0.5, 0.2, false).unwrap_err();
    assert!(matches!(
        err,
        MembraneError::VertexJump {
            capsule: 1,
            vertex: 4,
            ..
        }
    ));
    assert_eq!(err.invariant(), Some((1, Invariant::StepDisplacement)));
    let mut small = c.clone();
    for p in small.x.iter_mut() {
        p[0] *= 0.8;
        p[1] *= 0.8;
    }
    let err = check(&small, 2, None, 0.5, 0.2, false).unwrap_err();
    assert_eq!(err.invariant(), Some((2, Invariant::Area)));
    assert!(check(&c, 0, Some(&c.x), 0.5, 0.2, true).is_ok());
}

#[test]
fn taylor_deformation_of_an_ellipse_and_mass() {
    let c = Capsule::ellipse([3.0, -2.0], 20.0, Some(400), 2.0, 2.25).unwrap();
    // semi-axes 10 * 1.5 and 10 / 1.5: D = (1.5 - 1/1.5)/(1.5 + 1/1.5)
    let want = (1.5 - 1.0 / 1.5) / (1.5 + 1.0 / 1.5);
    let d = diagnose(&c);
    assert!((d.taylor - want).abs() < 1e-4, "{} vs {want}", d.taylor);
    assert!(d.orientation.abs() < 1e-9);
    assert!((c.vertex_mass * 400.0 - 2.0 * std::f64::consts::PI * 100.0).abs() < 1e-9);
}

#[test]
fn hydrodynamic_element_forces_have_the_right_signs_and_totals() {
    use capflow::ib::Probe;
    let c = Capsule::circle([0.0, 0.0], 20.0, Some(200), 1.0).unwrap();
    let m = c.markers();
    // uniform overpressure: compressive, no net force
    let probes: Vec<Probe> = m
        .iter()
        .map(|_| Probe {
            drho: 0.03,
            ..Probe::default()
        })
        .collect();
    let fe = element_hydro_forces(&c, &probes);
    let tot = fe.iter().fold([0.0; 2], |a, b| [a[0] + b[0], a[1] + b[1]]);
    assert!(tot[0].abs() < 1e-15 && tot[1].abs() < 1e-15);
    for (f, p) in fe.iter().zip(&m) {
        assert!(
            f[0] * p[0] + f[1] * p[1] < 0.0,
            "overpressure must push inward"
        );
    }
    // pressure falling along x, p - p0 = -G x: net force +G A along x (the push of
    // a pressure gradient on the enclosed area)
    let g = 1e-4;
    let probes: Vec<Probe> = m
        .iter()
        .map(|p| Probe {
            drho: -g * p[0] / capflow::lattice::CS2,
            ..Probe::default()
        })
        .collect();
    let tot = element_hydro_forces(&c, &probes)
        .iter()
        .fold([0.0; 2], |a, b| [a[0] + b[0], a[1] + b[1]]);
    let a = c.area();
    assert!(
        (tot[0] - g * a).abs() < 1e-3 * g * a && tot[1].abs() < 1e-12,
        "{tot:?} vs {}",
        g * a
    );
    // a uniform viscous stress has no net traction on a closed curve; a pure shear
    // sigma_xy = s pulls the right-hand side up (+y) and the top to the right
    let s = 2e-3;
    let probes: Vec<Probe> = m
        .iter()
        .map(|_| Probe {
            stress: [0.0, s, 0.0],
            ..Probe::default()
        })
        .collect();
    let fe = element_hydro_forces(&c, &probes);
    let tot = fe.iter().fold([0.0; 2], |a, b| [a[0] + b[0], a[1] + b[1]]);
    assert!(tot[0].abs() < 1e-15 && tot[1].abs() < 1e-15);
    let right = m.iter().position(|p| p[0] > 9.9).unwrap();
    assert!(fe[right][1] > 0.0 && fe[right][0].abs() < 0.05 * fe[right][1]);
    // element forces are handed half to each vertex: totals unchanged
    let mut fv = vec![[0.0; 2]; c.nv()];
    add_element_forces_to_vertices(&fe, &mut fv);
    let tv = fv.iter().fold([0.0; 2], |a, b| [a[0] + b[0], a[1] + b[1]]);
    assert!((tv[0] - tot[0]).abs() < 1e-15 && (tv[1] - tot[1]).abs() < 1e-15);
}

/// Cost of the membrane side of one step at the paper's largest capsule
/// (r = 375 nodes, nv = 1178): internal forces and the stencils of the markers,
/// vertices and probes. Run with `--ignored --nocapture`.
#[test]
#[ignore]
fn membrane_cost_per_step_at_paper_size() {
    use capflow::domain::{Domain, EdgeBc};
    use capflow::ib::{build_stencils, TransferKernel};
    let d = Domain::new_box(1500, 500, [EdgeBc::Wall; 4], 1.0);
    let c = Capsule::ellipse([500.0, 250.0], 375.0, None, 1.0, 1.1).unwrap();
    let p = MembraneParams::default();
    let mut pts = c.markers();
    pts.extend_from_slice(&c.x);
    pts.extend(c.probe_points(1.2));
    let caps = vec![c];
    let n = 200;
    let t = std::time::Instant::now();
    for _ in 0..n {
        std::hint::black_box(internal_forces(&caps, &p));
    }
    eprintln!(
        "nv {}: internal forces {:.1} us",
        caps[0].nv(),
        t.elapsed().as_secs_f64() / n as f64 * 1e6
    );
    for k in [
        TransferKernel::Mls,
        TransferKernel::Peskin4,
        TransferKernel::Roma3,
    ] {
        let t = std::time::Instant::now();
        for _ in 0..n {
            std::hint::black_box(build_stencils(k, &pts, &d).unwrap());
        }
        eprintln!(
            "{k:?}: stencils of {} points {:.1} us",
            pts.len(),
            t.elapsed().as_secs_f64() / n as f64 * 1e6
        );
    }
}

#[test]
fn placement_check_refuses_walls_solids_and_overlaps() {
    use capflow::domain::{Domain, EdgeBc};
    use capflow::membrane::invariants::check_placement;
    let mut d = Domain::new_box(
        60,
        30,
        [
            EdgeBc::Periodic,
            EdgeBc::Periodic,
            EdgeBc::Wall,
            EdgeBc::Wall,
        ],
        1.0,
    );
    let ok = Capsule::circle([10.0, 14.5], 12.0, None, 1.0).unwrap();
    assert!(check_placement(std::slice::from_ref(&ok), &d, 2.0).is_ok());
    // across the periodic edge is fine
    let wrap = Capsule::circle([1.0, 14.5], 12.0, None, 1.0).unwrap();
    assert!(check_placement(&[wrap], &d, 2.0).is_ok());
    // too close to the bottom wall (at y = -0.5)
    let low = Capsule::circle([30.0, 6.5], 12.0, None, 1.0).unwrap();
    let e = check_placement(&[ok.clone(), low], &d, 2.0).unwrap_err();
    assert!(
        matches!(e, MembraneError::Placement { capsule: 1, .. }),
        "{e}"
    );
    // overlapping capsules
    let over = Capsule::circle([18.0, 14.5], 12.0, None, 1.0).unwrap();
    assert!(check_placement(&[ok.clone(), over], &d, 2.0).is_err());
    // a solid block near the capsule
    let i = d.idx(17, 14);
    d.solid[i] = true;
    assert!(check_placement(&[ok], &d, 2.0).is_err());
}

#[test]
fn wrap_periodic_moves_capsules_back_by_one_lattice_length() {
    use capflow::domain::{Domain, EdgeBc};
    use capflow::ib::TransferKernel;
    use capflow::membrane::{CapsuleSystem, Coupling};
    let d = Domain::new_box(
        50,
        30,
        [
            EdgeBc::Periodic,
            EdgeBc::Periodic,
            EdgeBc::Wall,
            EdgeBc::Wall,
        ],
        1.0,
    );
    let mut a = Capsule::circle([53.0, 14.5], 10.0, None, 1.0).unwrap();
    a.x_prev = Some(a.x.clone());
    let b = Capsule::circle([-2.0, 14.5], 10.0, None, 1.0).unwrap();
    let mut sys = CapsuleSystem::new(
        vec![a, b],
        MembraneParams::default(),
        TransferKernel::Mls,
        Coupling::Peskin,
    );
    sys.wrap_periodic(&d);
    let g = sys.diagnostics();
    assert!((g[0].centre[0] - 3.0).abs() < 1e-12 && (g[1].centre[0] - 48.0).abs() < 1e-12);
    assert!((g[0].centre[1] - 14.5).abs() < 1e-12);
    let xp = sys.capsules[0].x_prev.as_ref().unwrap();
    assert!(
        (xp[0][0] - sys.capsules[0].x[0][0]).abs() < 1e-12,
        "history moves too"
    );
}
