//! Tests of the in-place step ([`super`]): the two-buffer step's bits everywhere.

use super::super::{CpuBackend, Layout, Storage};
use super::Form;
use crate::backend::Backend;
use crate::domain::{Domain, EdgeBc, Profile};
use crate::ib::Stencils;
use crate::lattice::{equilibrium, Real, Q, W};

/// The domains the comparison runs: every edge rule, corners of two open edges,
/// obstacles, a moving wall, periodic wraps, rows starting and ending in solid.
fn domains() -> Vec<(&'static str, Domain)> {
    let vel = EdgeBc::Velocity {
        u_max: 0.03,
        profile: Profile::Parabolic,
    };
    let mut a = Domain::new_box(
        30,
        18,
        [
            vel,
            EdgeBc::Convective,
            EdgeBc::Wall,
            EdgeBc::MovingWall { speed: 0.02 },
        ],
        0.75,
    );
    for y in 6..11 {
        a.solid[y * 30 + 12] = true;
    }
    a.body_force = [1e-5, 2e-6];
    let mut b = Domain::new_box(24, 16, [EdgeBc::Periodic; 4], 0.6);
    b.solid[5 * 24 + 7] = true;
    b.solid[5 * 24 + 8] = true;
    b.body_force = [2e-6, -1e-6];
    let c = Domain::new_box(
        20,
        14,
        [
            vel,
            EdgeBc::ZeroGradient,
            EdgeBc::Pressure { rho: 1.0 },
            EdgeBc::Convective,
        ],
        0.9,
    );
    let d = Domain::new_box(
        22,
        12,
        [
            EdgeBc::Periodic,
            EdgeBc::Periodic,
            EdgeBc::Wall,
            EdgeBc::ZeroGradient,
        ],
        1.0,
    );
    let e = crate::backend::test_domains::default_expansion(30);
    vec![
        ("walls", a),
        ("periodic", b),
        ("open corners", c),
        ("periodic + open", d),
        ("expansion", e),
    ]
}

/// A random state near rest (deterministic).
fn random_state(b: &mut CpuBackend<f64>, d: &Domain, seed: u64) {
    let mut s = b.save_state();
    let mut x = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    let mut rnd = || {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let nodes = d.nx * d.ny;
    for n in (0..nodes).filter(|&n| !d.solid[n]) {
        let eq = equilibrium(0.04 * rnd(), [0.1 * rnd(), 0.1 * rnd()]);
        for i in 0..Q {
            s.g[i * nodes + n] = eq[i] + 0.02 * W[i] * rnd();
        }
    }
    for v in s.extra.iter_mut() {
        *v = 0.02 * rnd();
    }
    b.load_state(&s);
}

/// Probes at every fluid node next to an edge or a solid, and a few inside.
fn probes(d: &Domain) -> Stencils {
    let mut st = Stencils {
        start: vec![0],
        node: vec![],
        weight: vec![],
    };
    for n in 0..d.nx * d.ny {
        let (x, y) = (n % d.nx, n / d.nx);
        let near = x == 0 || y == 0 || x == d.nx - 1 || y == d.ny - 1 || n % 7 == 0;
        if near && !d.solid[n] {
            st.node.extend([n as u32, ((n + 1) % (d.nx * d.ny)) as u32]);
            st.weight.extend([0.75, 0.25]);
            st.start.push(st.node.len() as u32);
        }
    }
    st
}

fn compare(name: &str, at: &str, a: &mut CpuBackend<f64>, b: &mut CpuBackend<f64>, pr: &Stencils) {
    let (sa, sb) = (a.save_state(), b.save_state());
    if let Some(k) = (0..sa.g.len()).find(|&k| sa.g[k].to_bits() != sb.g[k].to_bits()) {
        let nodes = sa.g.len() / Q;
        panic!(
            "{name}, {at}: population {} of node {} differs: {} in place, {} two-buffer",
            k / nodes,
            k % nodes,
            sa.g[k],
            sb.g[k]
        );
    }
    if let Some(k) = (0..sa.extra.len()).find(|&k| sa.extra[k].to_bits() != sb.extra[k].to_bits()) {
        panic!(
            "{name}, {at}: convective history slot {k} differs: {} in place, {} two-buffer",
            sa.extra[k], sb.extra[k]
        );
    }
    let (fa, fb) = (a.fields(), b.fields());
    if let Some(n) = (0..fa.drho.len())
        .find(|&n| (fa.drho[n], fa.ux[n], fa.uy[n]) != (fb.drho[n], fb.ux[n], fb.uy[n]))
    {
        panic!("{name}, {at}: fields differ at node {n}");
    }
    let (pa, pb) = (a.interpolate(pr), b.interpolate(pr));
    for (k, (x, y)) in pa.iter().zip(&pb).enumerate() {
        assert_eq!(
            format!("{x:?}"),
            format!("{y:?}"),
            "{name}, {at}: probe {k} differs"
        );
    }
}

/// The in-place step gives the two-buffer step's bits on every domain, in both
/// forms, through save and load, with marker forces and on several threads.
#[test]
fn in_place_gives_the_two_buffer_bits() {
    for (name, d) in domains() {
        let layout = || Layout::new(&d, true);
        let pr = probes(&d);
        for threads in [1, 2, 3] {
            let mut two = CpuBackend::<f64>::with_storage(&d, 1, layout(), Storage::TwoBuffers);
            assert_eq!(two.storage(), Storage::TwoBuffers);
            let mut one = CpuBackend::<f64>::with_storage(&d, threads, layout(), Storage::InPlace);
            assert_eq!(
                one.storage(),
                Storage::InPlace,
                "{name}: the in-place step refused the domain"
            );
            random_state(&mut one, &d, 7);
            random_state(&mut two, &d, 7);
            if threads == 3 {
                one.set_chunks(d.ny);
            }
            let force = Stencils {
                start: vec![0, 2, 4],
                node: [
                    d.nx + 3,
                    d.nx + 4,
                    d.nx * (d.ny / 2) + d.nx / 2,
                    d.nx * (d.ny - 1) - 2,
                ]
                .map(|n| n as u32)
                .to_vec(),
                weight: vec![0.5; 4],
            };
            let mut done = 0;
            for (k, n) in [1u64, 1, 2, 3, 1, 4].into_iter().enumerate() {
                if k == 2 {
                    one.set_marker_forces(&force, &[[1e-4, -2e-5], [-3e-5, 5e-5]]);
                    two.set_marker_forces(&force, &[[1e-4, -2e-5], [-3e-5, 5e-5]]);
                }
                one.step(n);
                two.step(n);
                done += n;
                let form = if done % 2 == 1 {
                    Form::Streamed
                } else {
                    Form::Post
                };
                assert_eq!(one.form(), form);
                compare(
                    name,
                    &format!("{threads} threads, step {done}"),
                    &mut one,
                    &mut two,
                    &pr,
                );
            }
            // a state saved in the streamed form goes on as if never saved
            assert_eq!(one.form(), Form::Post);
            one.step(1);
            two.step(1);
            let s = one.save_state();
            let mut back = CpuBackend::<f64>::with_storage(&d, threads, layout(), Storage::InPlace);
            back.load_state(&s);
            back.set_marker_forces(&force, &[[1e-4, -2e-5], [-3e-5, 5e-5]]);
            back.step(3);
            two.step(3);
            compare(name, "after a load", &mut back, &mut two, &pr);
            // the comparison sees one step of difference
            back.step(1);
            let (sa, sb) = (back.save_state(), two.save_state());
            assert_ne!(sa.g, sb.g, "{name}: one more step went unseen");
            two.step(1);
        }
    }
}

/// f32 too, where the vector loop and its tail differ from f64 in lanes.
#[test]
fn in_place_f32_matches_two_buffers() {
    for (name, d) in domains() {
        let mut a = CpuBackend::<f32>::with_storage(&d, 2, Layout::new(&d, true), Storage::InPlace);
        let mut b =
            CpuBackend::<f32>::with_storage(&d, 2, Layout::new(&d, false), Storage::TwoBuffers);
        assert_eq!(
            (a.storage(), b.storage()),
            (Storage::InPlace, Storage::TwoBuffers)
        );
        for n in [1, 4, 7] {
            a.step(n);
            b.step(n);
            let (sa, sb) = (a.save_state(), b.save_state());
            assert!(
                sa.g.iter()
                    .zip(&sb.g)
                    .all(|(x, y)| x.to_bits() == y.to_bits()),
                "{name}: f32 populations differ after {n} more steps"
            );
            assert_eq!(a.fields(), b.fields(), "{name}: f32 fields");
        }
        let _ = f32::NAME;
    }
}

/// Random obstacles (single nodes, diagonal pairs, one-node gaps) under every
/// combination of edge rules: where the in-place step takes a domain it gives the
/// two-buffer bits, and where it refuses one the reason is printed.
#[test]
fn random_obstacles_give_the_two_buffer_bits() {
    let vel = EdgeBc::Velocity {
        u_max: 0.02,
        profile: Profile::Uniform,
    };
    let edges = [
        [vel, EdgeBc::Convective, EdgeBc::Wall, EdgeBc::Wall],
        [
            EdgeBc::Periodic,
            EdgeBc::Periodic,
            EdgeBc::Periodic,
            EdgeBc::Periodic,
        ],
        [
            vel,
            EdgeBc::ZeroGradient,
            EdgeBc::MovingWall { speed: 0.01 },
            EdgeBc::Pressure { rho: 1.0 },
        ],
        [
            EdgeBc::Pressure { rho: 1.01 },
            EdgeBc::Pressure { rho: 1.0 },
            EdgeBc::Periodic,
            EdgeBc::Periodic,
        ],
    ];
    let mut x = 12345u64;
    let mut rnd = |m: usize| {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((x >> 33) as usize) % m
    };
    let (mut taken, mut refused) = (0, 0);
    for (k, e) in edges.iter().enumerate() {
        for trial in 0..12 {
            let (nx, ny) = (16 + rnd(10), 10 + rnd(8));
            let mut d = Domain::new_box(nx, ny, *e, 0.8);
            for o in 0..(3 + rnd(12)) {
                // every third obstacle anywhere, edges included
                let (px, py) = if o % 3 == 0 {
                    (rnd(nx - 1), rnd(ny - 1))
                } else {
                    (2 + rnd(nx - 4), 2 + rnd(ny - 4))
                };
                d.solid[py * nx + px] = true;
                if rnd(2) == 0 {
                    d.solid[(py + 1) * nx + px + 1] = true;
                }
            }
            d.body_force = [1e-5, 0.0];
            let mut a =
                CpuBackend::<f64>::with_storage(&d, 2, Layout::new(&d, true), Storage::InPlace);
            let mut b =
                CpuBackend::<f64>::with_storage(&d, 2, Layout::new(&d, true), Storage::TwoBuffers);
            if a.storage() != Storage::InPlace {
                refused += 1;
                let why = super::unsupported(&a.plan, &d.solid);
                eprintln!("edges {k}, trial {trial}: refused: {why:?}");
                continue;
            }
            taken += 1;
            for n in [1, 2, 5] {
                a.step(n);
                b.step(n);
                let (sa, sb) = (a.save_state(), b.save_state());
                let bad = (0..sa.g.len()).find(|&i| sa.g[i].to_bits() != sb.g[i].to_bits());
                assert!(
                    bad.is_none(),
                    "edges {k}, trial {trial}: population {:?} differs",
                    bad.map(|i| (i / (nx * ny), i % (nx * ny)))
                );
                assert_eq!(sa.extra, sb.extra, "edges {k}, trial {trial}: history");
                assert_eq!(a.fields(), b.fields(), "edges {k}, trial {trial}: fields");
            }
        }
    }
    eprintln!("{taken} domains in place, {refused} refused");
    assert!(taken > 0);
}
