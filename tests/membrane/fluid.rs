//! Capsules coupled to the CPU fluid (f64): rest states stay at rest, an elliptic
//! capsule relaxes to a circle, a capsule on the axis of body-force-driven Poiseuille
//! flow stays on the axis at a steady speed below u_max, and the two coupling methods
//! agree. Small lattices so each test runs in seconds.

use capflow::backend::cpu::CpuBackend;
use capflow::backend::Backend;
use capflow::domain::{Domain, EdgeBc};
use capflow::ib::TransferKernel;
use capflow::lattice::units::Units;
use capflow::membrane::{
    Capsule, CapsuleSystem, Coupling, DirectForcing, MembraneParams, Traction,
};

const TAU: f64 = 1.0;

fn backend(d: &Domain) -> CpuBackend<f64> {
    CpuBackend::<f64>::new(d, 1)
}

fn max_speed(sys: &CapsuleSystem) -> f64 {
    sys.capsules
        .iter()
        .flat_map(|c| c.v.iter())
        .map(|v| v[0].hypot(v[1]))
        .fold(0.0, f64::max)
}

#[test]
fn circular_capsule_in_fluid_at_rest_stays_at_rest() {
    let d = Domain::new_box(40, 36, [EdgeBc::Wall; 4], TAU);
    for coupling in [Coupling::Dynamic, Coupling::Peskin] {
        for kernel in [
            TransferKernel::Mls,
            TransferKernel::Peskin4,
            TransferKernel::Roma3,
        ] {
            let mut be = backend(&d);
            let c = Capsule::circle([19.3, 17.6], 12.0, None, 1.0).unwrap();
            let mut sys =
                CapsuleSystem::new(vec![c], MembraneParams::with_ks(0.05), kernel, coupling);
            let mut vmax: f64 = 0.0;
            for _ in 0..500 {
                sys.step(&mut be).unwrap();
                vmax = vmax.max(max_speed(&sys));
            }
            let f = be.fields();
            let umax = f.ux.iter().chain(&f.uy).fold(0.0f64, |a, b| a.max(b.abs()));
            assert!(
                vmax < 1e-10 && umax < 1e-10,
                "{coupling:?} {kernel:?}: vertex {vmax:e}, fluid {umax:e}"
            );
        }
    }
}

/// Relax an ellipse (aspect 1.4, diameter 12, k_s 0.04) in a closed box of fluid at rest; returns
/// (initial D, final D, A/A0, centre drift, steps).
fn relax(coupling: Coupling, kernel: TransferKernel) -> (f64, f64, f64, f64, usize) {
    let d = Domain::new_box(40, 40, [EdgeBc::Wall; 4], TAU);
    let mut be = backend(&d);
    let centre = [19.5, 19.5];
    let c = Capsule::ellipse(centre, 12.0, None, 1.0, 1.4).unwrap();
    let mut sys = CapsuleSystem::new(vec![c], MembraneParams::with_ks(0.04), kernel, coupling);
    let d0 = sys.diagnostics()[0].taylor;
    let mut steps = 0;
    while steps < 60_000 {
        sys.step(&mut be).unwrap();
        steps += 1;
        if steps % 200 == 0 && sys.diagnostics()[0].taylor < 1e-3 {
            break;
        }
    }
    let g = sys.diagnostics()[0];
    let drift = (g.centre[0] - centre[0]).hypot(g.centre[1] - centre[1]);
    (d0, g.taylor, g.area_ratio, drift, steps)
}

#[test]
fn elliptic_capsule_in_fluid_at_rest_relaxes_to_a_circle() {
    for coupling in [Coupling::Peskin, Coupling::Dynamic] {
        let (d0, d1, ar, drift, steps) = relax(coupling, TransferKernel::Mls);
        eprintln!("{coupling:?}: D {d0:.4} -> {d1:.2e} in {steps} steps, A/A0 {ar:.5}, centre drift {drift:.2e}");
        assert!(d1 < 2e-3, "{coupling:?}: still deformed, D = {d1}");
        assert!((ar - 1.0).abs() < 0.01, "{coupling:?}: A/A0 = {ar}");
        assert!(drift < 1e-3, "{coupling:?}: centre drifted {drift}");
    }
}

/// Outcome of a capsule on the axis of a Poiseuille channel.
#[derive(Debug, Clone, Copy)]
struct Channel {
    /// Steady capsule speed / u_max.
    speed: f64,
    /// max |y_cm - axis| / d over the run.
    offset: f64,
    /// Taylor deformation at the end.
    taylor: f64,
    /// Taylor deformation at a quarter of the run.
    taylor_quarter: f64,
    /// Relative change of the speed over the last 1000 steps.
    unsteady: f64,
    /// A / A0 at the end.
    area_ratio: f64,
    /// Smallest and largest element length / rest length at the end.
    spacing: [f64; 2],
    /// |sum of the forces handed to the fluid - sum of the membrane's total force| at
    /// the last step (dynamic: internal + hydrodynamic + body force on the mass).
    imbalance: f64,
}

const H: usize = 32;
const U_MAX: f64 = 0.005;

/// Run options of [`channel_at`].
#[derive(Debug, Clone, Copy)]
struct Opts {
    traction: Traction,
    mass_ratio: f64,
    forcing: DirectForcing,
    iters: u32,
}

impl Default for Opts {
    fn default() -> Self {
        Self {
            traction: Traction::Outside,
            mass_ratio: 1.0,
            forcing: DirectForcing::Newton,
            iters: 1,
        }
    }
}

fn channel(r_over_d: f64, ca: f64, coupling: Coupling, o: Opts, steps: usize) -> Channel {
    channel_at(H, U_MAX, r_over_d, ca, coupling, o, steps)
}

/// A capsule of diameter `r_over_d d` on the axis of a body-force Poiseuille channel of
/// height `h` (length 3 h, periodic), tau = 1, MLS, run for `steps`.
fn channel_at(
    h: usize,
    u_max: f64,
    r_over_d: f64,
    ca: f64,
    coupling: Coupling,
    o: Opts,
    steps: usize,
) -> Channel {
    let nu = Units::nu_from_tau(TAU);
    let (nx, ny) = (3 * h, h);
    let g = 8.0 * nu * u_max / (h * h) as f64;
    let mut d = Domain::new_box(
        nx,
        ny,
        [
            EdgeBc::Periodic,
            EdgeBc::Periodic,
            EdgeBc::Wall,
            EdgeBc::Wall,
        ],
        TAU,
    );
    d.body_force = [g, 0.0];
    let prof = |y: usize| g / (2.0 * nu) * (y as f64 + 0.5) * (ny as f64 - 0.5 - y as f64);
    d.init_u = Some((0..nx * ny).map(|n| [prof(n / nx), 0.0]).collect());
    let mut be = backend(&d);
    let axis = (ny as f64 - 1.0) / 2.0;
    let r = r_over_d * h as f64;
    let c = Capsule::circle([nx as f64 / 4.0, axis], r, None, o.mass_ratio).unwrap();
    let p = MembraneParams {
        traction: o.traction,
        ..MembraneParams::with_ks(nu * u_max / ca)
    };
    let mut sys = CapsuleSystem::new(vec![c], p, TransferKernel::Mls, coupling);
    sys.direct_forcing = o.forcing;
    sys.forcing_iterations = o.iters;
    let mut offset: f64 = 0.0;
    let mut taylor_quarter = 0.0;
    let mut hist = Vec::with_capacity(steps);
    for k in 0..steps {
        sys.step(&mut be).unwrap();
        let g = sys.diagnostics()[0];
        offset = offset.max((g.centre[1] - axis).abs() / h as f64);
        hist.push(g.velocity[0]);
        if k + 1 == steps / 4 {
            taylor_quarter = g.taylor;
        }
    }
    let avg = |s: &[f64]| s.iter().sum::<f64>() / s.len() as f64;
    let last = avg(&hist[steps - 200..]);
    let before = avg(&hist[steps - 1200..steps - 1000]);
    let c = &sys.capsules[0];
    let n = c.nv();
    let ratios: Vec<f64> = (0..n)
        .map(|e| {
            let (a, b) = (c.x[e], c.x[(e + 1) % n]);
            (b[0] - a[0]).hypot(b[1] - a[1]) / c.rest.l0[e]
        })
        .collect();
    let spacing = [
        ratios.iter().copied().fold(f64::INFINITY, f64::min),
        ratios.iter().copied().fold(0.0, f64::max),
    ];
    let l = &sys.last;
    let body = if coupling == Coupling::Dynamic && o.traction == Traction::Outside {
        c.vertex_mass * n as f64 * g
    } else {
        0.0
    };
    let imbalance = (l.on_fluid[0][0] - l.internal[0][0] - l.hydrodynamic[0][0] - body)
        .hypot(l.on_fluid[0][1] - l.internal[0][1] - l.hydrodynamic[0][1]);
    let g = sys.diagnostics()[0];
    Channel {
        speed: last / u_max,
        offset,
        taylor: g.taylor,
        taylor_quarter,
        unsteady: (last - before).abs() / last,
        area_ratio: g.area_ratio,
        spacing,
        imbalance,
    }
}

fn run(r_over_d: f64, ca: f64, coupling: Coupling, steps: usize) -> Channel {
    let c = channel(r_over_d, ca, coupling, Opts::default(), steps);
    eprintln!("{coupling:?} r/d {r_over_d} Ca {ca}: {c:?}");
    c
}

const STEPS: usize = 12_000;

/// Issue 4: on the axis, steady speed below u_max, and the two couplings agree on it
/// within 2 % at r/d = 0.25, 0.5 and 0.75.
#[test]
fn poiseuille_capsule_stays_on_axis_and_couplings_agree_on_its_steady_speed() {
    // steadiness over the last 1000 steps of 12000: r/d 0.75 is the slowest to settle
    // for both couplings (measured 3.8e-3 dynamic, 1.6e-3 peskin)
    for (rd, steady) in [(0.25, 1e-4), (0.5, 1e-4), (0.75, 5e-3)] {
        let dy = run(rd, 0.05, Coupling::Dynamic, STEPS);
        let pe = run(rd, 0.05, Coupling::Peskin, STEPS);
        for c in [dy, pe] {
            assert!(c.offset < 1e-3, "r/d {rd}: left the axis: {c:?}");
            assert!(c.speed < 1.0 && c.speed > 0.5, "r/d {rd}: speed {c:?}");
            assert!(c.unsteady < steady, "r/d {rd}: not steady: {c:?}");
        }
        let rel = (dy.speed - pe.speed).abs() / pe.speed;
        eprintln!(
            "r/d {rd}: dynamic {:.4}, peskin {:.4} (of u_max), differ by {:.2}%",
            dy.speed,
            pe.speed,
            100.0 * rel
        );
        assert!(rel < 0.02, "r/d {rd}: couplings disagree: {dy:?} vs {pe:?}");
    }
}

/// The default load, the jump across the membrane, against peskin (whose massless
/// membrane has fluid on both sides too) and against the paper's outside traction,
/// in the same channel: the jump leaves no drag of its own (see
/// `membrane::coupling`, "The fluid's load"). Measured (f64): 0.24 %, 0.34 % and
/// 1.63 % from peskin at r/d = 0.25, 0.5 and 0.75; the plain probe difference
/// (`JumpAtProbes`) is slower by 1.39 % and 1.67 % at the first two, which the 1 %
/// bound there catches.
#[test]
fn poiseuille_jump_traction_agrees_with_peskin() {
    let jump = Opts {
        traction: Traction::Jump,
        ..Opts::default()
    };
    for (rd, bound) in [(0.25, 0.01), (0.5, 0.01), (0.75, 0.02)] {
        let j = channel(rd, 0.05, Coupling::Dynamic, jump, STEPS);
        let pe = channel(rd, 0.05, Coupling::Peskin, jump, STEPS);
        let rel = (j.speed - pe.speed).abs() / pe.speed;
        eprintln!(
            "r/d {rd}: jump {:.4} (D {:.2e}, A/A0 {:.6}), peskin {:.4} (D {:.2e}), differ by {:.2}%",
            j.speed,
            j.taylor,
            j.area_ratio,
            pe.speed,
            pe.taylor,
            100.0 * rel
        );
        assert!(j.offset < 1e-3, "r/d {rd}: left the axis: {j:?}");
        assert!(j.imbalance < 1e-10, "r/d {rd}: {j:?}");
        assert!(rel < bound, "r/d {rd}: {j:?} vs {pe:?}");
    }
}

fn speed_falls_as_r_over_d_grows(coupling: Coupling, steady: f64) {
    let mut speeds = Vec::new();
    for rd in [0.25, 0.5, 0.75] {
        let c = run(rd, 0.05, coupling, STEPS);
        assert!(c.offset < 1e-3, "left the axis: {c:?}");
        assert!(c.speed < 1.0, "faster than u_max: {c:?}");
        assert!(c.unsteady < steady, "not steady: {c:?}");
        speeds.push(c.speed);
    }
    assert!(
        speeds.windows(2).all(|w| w[1] < w[0]),
        "{coupling:?}: speed must fall as r/d grows: {speeds:?}"
    );
}

#[test]
fn poiseuille_speed_falls_as_r_over_d_grows_peskin() {
    speed_falls_as_r_over_d_grows(Coupling::Peskin, 2e-3);
}

/// At r/d = 0.75 the speed still changes by ~0.4 % over the last 1000 of 12000 steps
/// (peskin: 0.16 %), hence the looser steadiness bound here.
#[test]
fn poiseuille_speed_falls_as_r_over_d_grows_dynamic() {
    speed_falls_as_r_over_d_grows(Coupling::Dynamic, 5e-3);
}

fn deforms_more_at_larger_ca(coupling: Coupling) {
    let soft = run(0.5, 0.2, coupling, 8000);
    let stiff = run(0.5, 0.05, coupling, 8000);
    assert!(
        soft.taylor > 1.5 * stiff.taylor,
        "{coupling:?}: {soft:?} vs {stiff:?}"
    );
    assert!(soft.offset < 1e-3 && stiff.offset < 1e-3);
}

#[test]
fn poiseuille_capsule_deforms_more_at_larger_ca_peskin() {
    deforms_more_at_larger_ca(Coupling::Peskin);
}

#[test]
fn poiseuille_capsule_deforms_more_at_larger_ca_dynamic() {
    deforms_more_at_larger_ca(Coupling::Dynamic);
}

/// Formerly a known issue (with [`DirectForcing::Length`] the dynamic capsule kept
/// flattening: Taylor D 0.004 at 8000 steps, 0.055 at 32000, vertex spacing 0.73-1.29
/// dx, speed 0.821 against peskin's 0.850). Now: the same speed within 2 % after 32000
/// steps, no creep of the deformation, the area and the vertex spacing held.
#[test]
fn couplings_agree_at_r_over_d_half_on_long_runs_without_drift() {
    let dy = run(0.5, 0.05, Coupling::Dynamic, 32_000);
    let pe = run(0.5, 0.05, Coupling::Peskin, 32_000);
    let rel = (dy.speed - pe.speed).abs() / pe.speed;
    eprintln!("r/d 0.5, 32000 steps: differ by {:.2}%", 100.0 * rel);
    assert!(rel < 0.02, "differ by {:.2}%", 100.0 * rel);
    for c in [dy, pe] {
        assert!(c.unsteady < 1e-4, "not steady: {c:?}");
        assert!(c.taylor < 2e-3, "flattened: {c:?}");
        assert!(
            (c.taylor - c.taylor_quarter).abs() < 2e-4,
            "deformation still creeping: {c:?}"
        );
        assert!((c.area_ratio - 1.0).abs() < 1e-3, "area drift: {c:?}");
        // peskin, the reference, ends at 0.93-1.06 l0; the drift this guards against
        // (the `Length` reading with the cubic-spline kernel) reached 0.73-1.29
        assert!(
            c.spacing[0] > 0.9 && c.spacing[1] < 1.1,
            "vertex spacing drift: {c:?}"
        );
    }
}

/// Action = reaction in the dynamic coupling: the fluid receives, in total, exactly
/// the force the membrane's Newton step applied (internal + hydrodynamic + body force
/// on the membrane mass); peskin hands over the internal force.
#[test]
fn dynamic_coupling_hands_the_fluid_the_membranes_total_force() {
    for coupling in [Coupling::Dynamic, Coupling::Peskin] {
        let c = channel(0.5, 0.05, coupling, Opts::default(), 1200);
        // round-off of F = m (U - u)/dt with m ~ 4 and velocities ~ 4e-3
        assert!(c.imbalance < 1e-10, "{coupling:?}: {c:?}");
    }
    // the previous reading does not (it hands the fluid about 1/(mass_ratio R) of it)
    let o = Opts {
        forcing: DirectForcing::Length,
        ..Opts::default()
    };
    let c = channel(0.5, 0.05, Coupling::Dynamic, o, 1200);
    eprintln!("length: imbalance {:e}", c.imbalance);
    assert!(c.imbalance > 1e-6, "{c:?}");
}

/// The dynamic-vs-peskin gap at fixed Re, Ca, r/d = 0.5 and t* = t u_max / d = 3.75,
/// at d = 16 and d = 32 stays under 1 %. Measured: 0.08 % and 0.61 %. The `Length`
/// reading ([`DirectForcing::Length`]) gives 0.5 % and 2.8 % there, which this bound
/// would catch.
#[test]
fn gap_stays_small_at_two_resolutions() {
    let mut gaps = Vec::new();
    for (h, u, steps) in [(16, 0.01, 6000), (32, 0.005, 24000)] {
        let dy = channel_at(h, u, 0.5, 0.05, Coupling::Dynamic, Opts::default(), steps);
        let pe = channel_at(h, u, 0.5, 0.05, Coupling::Peskin, Opts::default(), steps);
        let rel = (dy.speed - pe.speed).abs() / pe.speed;
        eprintln!(
            "d {h}: dynamic {dy:?}\n      peskin {pe:?}\n      gap {:.2}%",
            100.0 * rel
        );
        gaps.push(rel);
    }
    assert!(gaps.iter().all(|&g| g < 0.01), "{gaps:?}");
}

/// The previous reading ([`DirectForcing::Length`], optionally with the jump traction,
/// other masses or more forcing passes) against the default, over r/d. Run with
/// `--ignored --nocapture`; set STEPS and CA to change the run length and Ca.
#[test]
#[ignore]
fn explore_direct_forcing_variants() {
    let steps: usize = std::env::var("STEPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(STEPS);
    let ca: f64 = std::env::var("CA")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0.05);
    for rd in [0.25, 0.5, 0.75] {
        for (name, o) in [
            ("newton outside", Opts::default()),
            (
                "newton jump",
                Opts {
                    traction: Traction::Jump,
                    ..Opts::default()
                },
            ),
            (
                "length outside",
                Opts {
                    forcing: DirectForcing::Length,
                    ..Opts::default()
                },
            ),
        ] {
            let c = channel(rd, ca, Coupling::Dynamic, o, steps);
            eprintln!("{name} r/d {rd}: {c:?}");
        }
        let c = channel(rd, ca, Coupling::Peskin, Opts::default(), steps);
        eprintln!("peskin r/d {rd}: {c:?}");
    }
}

/// An off-axis elliptic capsule in a small body-force channel (nothing symmetric to
/// hide behind), on `threads` CPU threads, f64.
fn off_axis_capsule(
    coupling: Coupling,
    kernel: TransferKernel,
    threads: usize,
) -> (CpuBackend<f64>, CapsuleSystem) {
    let nu = Units::nu_from_tau(TAU);
    let mut d = Domain::new_box(
        48,
        24,
        [
            EdgeBc::Periodic,
            EdgeBc::Periodic,
            EdgeBc::Wall,
            EdgeBc::Wall,
        ],
        TAU,
    );
    d.body_force = [8.0 * nu * U_MAX / (24.0 * 24.0), 0.0];
    let be = CpuBackend::<f64>::new(&d, threads);
    let c = Capsule::ellipse([12.3, 10.7], 9.0, None, 1.0, 1.2).unwrap();
    let sys = CapsuleSystem::new(vec![c], MembraneParams::with_ks(0.02), kernel, coupling);
    (be, sys)
}

#[test]
fn identical_runs_give_identical_bits() {
    let go = |coupling: Coupling, kernel: TransferKernel| {
        let (mut be, mut sys) = off_axis_capsule(coupling, kernel, 2);
        for _ in 0..400 {
            sys.step(&mut be).unwrap();
        }
        let f = be.fields();
        let mut bits: Vec<u64> = sys.capsules[0]
            .x
            .iter()
            .flat_map(|p| [p[0].to_bits(), p[1].to_bits()])
            .collect();
        bits.extend(f.ux.iter().chain(&f.uy).chain(&f.drho).map(|v| v.to_bits()));
        bits
    };
    for (c, k) in [
        (Coupling::Dynamic, TransferKernel::Mls),
        (Coupling::Peskin, TransferKernel::Peskin4),
        (Coupling::Dynamic, TransferKernel::Roma3),
    ] {
        assert_eq!(go(c, k), go(c, k), "{c:?} {k:?}");
    }
}

/// Restoring a saved state with a clone of the system made at the same step (what the
/// driver does to find the exact step where a run broke) repeats the run bit for bit,
/// for both couplings: the marker force field, which the saved populations do not
/// hold, is put back by `restore_marker_forces`.
#[test]
fn restoring_a_saved_state_repeats_the_run_bit_for_bit() {
    for coupling in [Coupling::Dynamic, Coupling::Peskin] {
        let (mut be, mut sys) = off_axis_capsule(coupling, TransferKernel::Mls, 1);
        for _ in 0..150 {
            sys.step(&mut be).unwrap();
        }
        let (state, saved) = (be.save_state(), sys.clone());
        for _ in 0..50 {
            sys.step(&mut be).unwrap();
        }
        let first: Vec<u64> = sys.capsules[0]
            .x
            .iter()
            .flat_map(|p| p.map(f64::to_bits))
            .collect();
        be.load_state(&state);
        let mut again = saved;
        again.restore_marker_forces(&mut be);
        for _ in 0..50 {
            again.step(&mut be).unwrap();
        }
        let second: Vec<u64> = again.capsules[0]
            .x
            .iter()
            .flat_map(|p| p.map(f64::to_bits))
            .collect();
        assert_eq!(first, second, "{coupling:?}");
    }
}
