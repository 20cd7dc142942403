//! The fluid's load on the membrane under each [`Traction`]: the jump (default) gives
//! no load in a field that is smooth across the membrane (uniform pressure offset,
//! any pressure or viscous stress linear in space), element by element; the plain
//! probe difference and the paper's outside traction do not. In a fluid at
//! hydrostatic rest a neutrally buoyant capsule stays where it is under the jump.

use capflow::backend::cpu::CpuBackend;
use capflow::backend::Backend;
use capflow::domain::{Domain, EdgeBc};
use capflow::ib::Probe;
use capflow::ib::TransferKernel;
use capflow::lattice::CS2;
use capflow::membrane::forces::element_loads;
use capflow::membrane::{
    Capsule, CapsuleSystem, Coupling, DirectForcing, MembraneParams, Traction,
};
use rand::{Rng, SeedableRng};

/// An elongated capsule (aspect 1.5, diameter 12) with every vertex jiggled by up to
/// 0.2 dx: nothing symmetric to hide behind.
fn capsule() -> Capsule {
    let mut c = Capsule::ellipse([20.3, 15.7], 12.0, None, 1.0, 1.5).unwrap();
    let mut rng = rand::rngs::StdRng::seed_from_u64(3);
    for p in c.x.iter_mut() {
        p[0] += rng.gen_range(-0.2..0.2);
        p[1] += rng.gen_range(-0.2..0.2);
    }
    c
}

/// The element loads of `traction` on `c` in the field `field(x) -> Probe`, with
/// probes placed as the coupling places them (probe distance 1.2 dx).
fn loads(c: &Capsule, traction: Traction, field: &dyn Fn([f64; 2]) -> Probe) -> Vec<[f64; 2]> {
    let h = MembraneParams::default().probe_distance;
    let sets: Vec<Vec<Probe>> = traction
        .probes()
        .iter()
        .map(|&(s, _)| c.probe_points(s * h).into_iter().map(field).collect())
        .collect();
    let refs: Vec<&[Probe]> = sets.iter().map(|v| v.as_slice()).collect();
    element_loads(c, traction.probes(), &refs)
}

fn max_abs(f: &[[f64; 2]]) -> f64 {
    f.iter().map(|v| v[0].hypot(v[1])).fold(0.0, f64::max)
}

fn total(f: &[[f64; 2]]) -> [f64; 2] {
    f.iter().fold([0.0; 2], |a, b| [a[0] + b[0], a[1] + b[1]])
}

#[test]
fn jump_load_vanishes_in_fields_linear_across_the_membrane() {
    let c = capsule();
    // a pressure offset (rho = 1.01) with a gradient, and a viscous stress with a
    // uniform part and gradients in both directions (lattice-sized magnitudes)
    let offset = |_: [f64; 2]| Probe {
        drho: 0.01,
        ..Probe::default()
    };
    let linear = |x: [f64; 2]| Probe {
        drho: 0.01 + 3e-5 * x[0] - 2e-5 * x[1],
        stress: [
            1e-5 + 2e-6 * x[1],
            -3e-6 + 1e-6 * x[0] - 4e-6 * x[1],
            5e-6 - 3e-6 * x[0],
        ],
        ..Probe::default()
    };
    let scale = |f: &dyn Fn([f64; 2]) -> Probe| max_abs(&loads(&c, Traction::Outside, f));
    for (name, field) in [
        ("offset", &offset as &dyn Fn([f64; 2]) -> Probe),
        ("linear", &linear),
    ] {
        let s = scale(field);
        let jump = loads(&c, Traction::Jump, field);
        let at_probes = loads(&c, Traction::JumpAtProbes, field);
        let outside = loads(&c, Traction::Outside, field);
        eprintln!(
            "{name}: max element load / outside's: jump {:.1e}, jump_at_probes {:.1e}; net: jump {:?}, jump_at_probes {:?}, outside {:?}",
            max_abs(&jump) / s,
            max_abs(&at_probes) / s,
            total(&jump),
            total(&at_probes),
            total(&outside)
        );
        // round-off of O(1e-2 * l) sums
        assert!(max_abs(&jump) < 1e-12 * s.max(1.0), "{name}: jump {jump:?}");
        assert!(s > 1e-4, "{name}: the field must load the outside traction");
        if name == "linear" {
            // one probe a side sees 2 h (n.grad) t on every element, a net force too
            assert!(max_abs(&at_probes) > 0.01 * s, "{name}: {at_probes:?}");
            let net = total(&at_probes);
            assert!(net[0].hypot(net[1]) > 1e-4, "{name}: {net:?}");
        } else {
            assert!(max_abs(&at_probes) < 1e-12, "{name}: {at_probes:?}");
        }
    }
}

/// A stress-free circular capsule (diameter 12, off-centre) in a closed box of fluid
/// at hydrostatic rest under a body force (`grad p = F`, set up from the start and
/// settled first). Returns the centre's drift and the
/// largest vertex displacement after `steps`, in dx.
fn hydrostatic(traction: Traction, forcing: DirectForcing, steps: usize) -> (f64, f64) {
    let (nx, ny) = (40, 44);
    let mut d = Domain::new_box(nx, ny, [EdgeBc::Wall; 4], 1.0);
    let f = [4e-6, -1e-5];
    d.body_force = f;
    let (xc, yc) = (nx as f64 / 2.0, ny as f64 / 2.0);
    // cs^2 grad rho = F
    d.init_drho = Some(
        (0..nx * ny)
            .map(|n| ((n % nx) as f64 - xc) * f[0] / CS2 + ((n / nx) as f64 - yc) * f[1] / CS2)
            .collect(),
    );
    let mut be = CpuBackend::<f64>::new(&d, 1);
    // the populations start at equilibrium without their first-order part
    // (-3/2 w_i e_i.F at tau = 1): let that start-up wave die out (max |u| 9e-7 after
    // 500 steps, falling 6x per 1000)
    be.step(10_000);
    let c = Capsule::circle([18.3, 23.6], 12.0, None, 1.0).unwrap();
    let x0 = c.x.clone();
    let g0 = capflow::membrane::diagnose(&c).centre;
    let p = MembraneParams {
        traction,
        ..MembraneParams::with_ks(0.02)
    };
    let mut sys = CapsuleSystem::new(vec![c], p, TransferKernel::Mls, Coupling::Dynamic);
    sys.direct_forcing = forcing;
    for _ in 0..steps {
        sys.step(&mut be).unwrap();
    }
    let g = sys.diagnostics()[0].centre;
    let moved = sys.capsules[0]
        .x
        .iter()
        .zip(&x0)
        .map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]))
        .fold(0.0, f64::max);
    ((g[0] - g0[0]).hypot(g[1] - g0[1]), moved)
}

/// A neutrally buoyant capsule in fluid at hydrostatic rest: under the jump the
/// pressure gradient that holds the fluid up gives it no load and no body force acts
/// on its mass, so it stays where it is, undeformed. The plain
/// probe difference lifts it (net `-2 h sum (n n l) . grad p`), and the outside
/// traction with the body force on the mass leaves `-h sum (n n l) . grad p`.
#[test]
fn neutrally_buoyant_capsule_in_hydrostatic_fluid_does_not_feel_the_gradient() {
    let steps = 1500;
    let newton = DirectForcing::Newton;
    let (drift, moved) = hydrostatic(Traction::Jump, newton, steps);
    let (drift_p, moved_p) = hydrostatic(Traction::JumpAtProbes, newton, steps);
    let (drift_o, moved_o) = hydrostatic(Traction::Outside, newton, steps);
    // the paper's direct forcing reads the same load
    let (drift_l, moved_l) = hydrostatic(Traction::Jump, DirectForcing::Length, steps);
    eprintln!(
        "after {steps} steps, centre drift / largest vertex displacement (dx): jump {drift:.2e} / {moved:.2e}, jump_at_probes {drift_p:.2e} / {moved_p:.2e}, outside {drift_o:.2e} / {moved_o:.2e}"
    );
    assert!(drift < 1e-10 && moved < 1e-10, "jump: {drift:e}, {moved:e}");
    assert!(
        drift_l < 1e-10 && moved_l < 1e-10,
        "jump, length: {drift_l:e}, {moved_l:e}"
    );
    assert!(drift_p > 1e-4, "jump_at_probes: {drift_p:e}");
    assert!(drift_o > 1e-4, "outside: {drift_o:e}");
}
