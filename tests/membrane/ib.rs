//! Transfer stencils: partition of unity, moment conditions, linear reproduction
//! (MLS), adjointness of interpolation and spreading, force conservation, walls,
//! solids, periodic wrap and deterministic bits.

use capflow::domain::{Domain, EdgeBc};
use capflow::ib::Stencils;
use capflow::ib::{
    build_stencils, build_stencils_parallel, gather, spread, IbError, TransferKernel,
};
use rand::{Rng, SeedableRng};

const KERNELS: [TransferKernel; 3] = [
    TransferKernel::Mls,
    TransferKernel::Peskin4,
    TransferKernel::Roma3,
];

fn walls(nx: usize, ny: usize) -> Domain {
    Domain::new_box(nx, ny, [EdgeBc::Wall; 4], 1.0)
}

fn channel(nx: usize, ny: usize) -> Domain {
    Domain::new_box(
        nx,
        ny,
        [
            EdgeBc::Periodic,
            EdgeBc::Periodic,
            EdgeBc::Wall,
            EdgeBc::Wall,
        ],
        1.0,
    )
}

fn random_points(rng: &mut impl Rng, n: usize, lo: [f64; 2], hi: [f64; 2]) -> Vec<[f64; 2]> {
    (0..n)
        .map(|_| [rng.gen_range(lo[0]..hi[0]), rng.gen_range(lo[1]..hi[1])])
        .collect()
}

/// sum w, sum w (x - X), sum w (y - Y) of point p, with node positions unwrapped
/// relative to the point (nearest image on periodic axes).
fn moments(st: &Stencils, d: &Domain, p: usize, at: [f64; 2]) -> [f64; 3] {
    let mut m = [0.0; 3];
    for (n, w) in st.entries(p) {
        let (x, y) = ((n % d.nx) as f64, (n / d.nx) as f64);
        let mut dx = x - at[0];
        dx -= (dx / d.nx as f64).round() * d.nx as f64;
        let dy = y - at[1];
        m[0] += w;
        m[1] += w * dx;
        m[2] += w * dy;
    }
    m
}

#[test]
fn interior_weights_sum_to_one_and_have_zero_first_moment() {
    let d = walls(24, 20);
    let mut rng = rand::rngs::StdRng::seed_from_u64(1);
    let pts = random_points(&mut rng, 200, [4.0, 4.0], [19.0, 15.0]);
    for k in KERNELS {
        let st = build_stencils(k, &pts, &d).unwrap();
        assert_eq!(st.len(), pts.len());
        for (p, at) in pts.iter().enumerate() {
            let m = moments(&st, &d, p, *at);
            assert!((m[0] - 1.0).abs() < 1e-13, "{k:?} sum {}", m[0]);
            assert!(
                m[1].abs() < 1e-13 && m[2].abs() < 1e-13,
                "{k:?} first moment {m:?}"
            );
        }
    }
}

#[test]
fn delta_second_moment_condition_sum_of_squares() {
    // Peskin 4-point: sum_j phi^2 = 3/8 per axis, so sum w^2 = 9/64; Roma: 1/4.
    let d = walls(24, 20);
    let mut rng = rand::rngs::StdRng::seed_from_u64(2);
    let pts = random_points(&mut rng, 50, [4.0, 4.0], [19.0, 15.0]);
    for (k, want) in [
        (TransferKernel::Peskin4, 9.0 / 64.0),
        (TransferKernel::Roma3, 0.25),
    ] {
        let st = build_stencils(k, &pts, &d).unwrap();
        for p in 0..pts.len() {
            let s2: f64 = st.entries(p).map(|(_, w)| w * w).sum();
            assert!((s2 - want).abs() < 1e-13, "{k:?}: {s2}");
        }
    }
}

#[test]
fn mls_reproduces_linear_fields_also_next_to_walls_and_solids() {
    let mut d = walls(24, 20);
    // a solid block in the middle
    for y in 8..12 {
        for x in 10..14 {
            let i = d.idx(x, y);
            d.solid[i] = true;
        }
    }
    let field = |x: f64, y: f64| [0.3 - 0.02 * x + 0.05 * y, 1.1 + 0.07 * x - 0.01 * y];
    let u: Vec<[f64; 2]> = (0..d.nx * d.ny)
        .map(|n| field((n % d.nx) as f64, (n / d.nx) as f64))
        .collect();
    let mut rng = rand::rngs::StdRng::seed_from_u64(3);
    let mut pts = random_points(&mut rng, 300, [0.0, 0.0], [23.0, 19.0]);
    pts.retain(|p| !(p[0] > 9.5 && p[0] < 13.5 && p[1] > 7.5 && p[1] < 11.5));
    let st = build_stencils(TransferKernel::Mls, &pts, &d).unwrap();
    let got = gather(&st, &u);
    for (p, g) in pts.iter().zip(&got) {
        let want = field(p[0], p[1]);
        assert!(
            (g[0] - want[0]).abs() < 1e-11 && (g[1] - want[1]).abs() < 1e-11,
            "at {p:?}: {g:?} vs {want:?}"
        );
    }
    // and the deltas, renormalised, still reproduce constants there
    for k in [TransferKernel::Peskin4, TransferKernel::Roma3] {
        let st = build_stencils(k, &pts, &d).unwrap();
        for p in 0..pts.len() {
            let s: f64 = st.entries(p).map(|(_, w)| w).sum();
            assert!((s - 1.0).abs() < 1e-13, "{k:?}");
            for (n, _) in st.entries(p) {
                assert!(!d.solid[n], "{k:?} uses a solid node");
            }
        }
    }
}

#[test]
fn interpolation_and_spreading_are_adjoint_and_conserve_force() {
    let d = channel(30, 22);
    let mut rng = rand::rngs::StdRng::seed_from_u64(4);
    let nodes = d.nx * d.ny;
    let u: Vec<[f64; 2]> = (0..nodes)
        .map(|_| [rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0)])
        .collect();
    // includes points across the periodic edge and near the walls
    let pts = random_points(&mut rng, 80, [-3.0, 0.0], [33.0, 21.0]);
    let forces: Vec<[f64; 2]> = (0..pts.len())
        .map(|_| [rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0)])
        .collect();
    for k in KERNELS {
        let st = build_stencils(k, &pts, &d).unwrap();
        let iu = gather(&st, &u);
        let lhs: f64 = iu
            .iter()
            .zip(&forces)
            .map(|(a, b)| a[0] * b[0] + a[1] * b[1])
            .sum();
        let mut sf = vec![[0.0; 2]; nodes];
        spread(&st, &forces, &mut sf);
        let rhs: f64 = u
            .iter()
            .zip(&sf)
            .map(|(a, b)| a[0] * b[0] + a[1] * b[1])
            .sum();
        assert!(
            (lhs - rhs).abs() < 1e-12 * lhs.abs().max(1.0),
            "{k:?}: {lhs} vs {rhs}"
        );
        // force conservation, per point and in total
        let tot_f = forces
            .iter()
            .fold([0.0; 2], |a, b| [a[0] + b[0], a[1] + b[1]]);
        let tot_s = sf.iter().fold([0.0; 2], |a, b| [a[0] + b[0], a[1] + b[1]]);
        assert!(
            (tot_f[0] - tot_s[0]).abs() < 1e-13 && (tot_f[1] - tot_s[1]).abs() < 1e-13,
            "{k:?}: {tot_f:?} vs {tot_s:?}"
        );
        for p in 0..pts.len() {
            let s: f64 = st.entries(p).map(|(_, w)| w).sum();
            assert!((s - 1.0).abs() < 1e-13, "{k:?} point {p} sum {s}");
        }
    }
}

#[test]
fn periodic_wrap_keeps_linear_reproduction_across_the_edge() {
    let d = channel(16, 12);
    // a field linear in y and periodic-consistent in x (constant in x)
    let st = build_stencils(TransferKernel::Mls, &[[0.2, 5.3], [15.7, 6.1]], &d).unwrap();
    for p in 0..2 {
        let xs: Vec<usize> = st.entries(p).map(|(n, _)| n % d.nx).collect();
        assert!(xs.contains(&15) && xs.contains(&0), "wraps: {xs:?}");
    }
    let m = moments(&st, &d, 0, [0.2, 5.3]);
    assert!((m[0] - 1.0).abs() < 1e-13 && m[1].abs() < 1e-13 && m[2].abs() < 1e-13);
}

#[test]
fn stencils_and_spreading_are_bitwise_deterministic() {
    let d = channel(40, 30);
    let mut rng = rand::rngs::StdRng::seed_from_u64(5);
    let pts = random_points(&mut rng, 100, [0.0, 2.0], [40.0, 28.0]);
    let forces: Vec<[f64; 2]> = (0..pts.len())
        .map(|_| [rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0)])
        .collect();
    for k in KERNELS {
        let a = build_stencils(k, &pts, &d).unwrap();
        let b = build_stencils(k, &pts, &d).unwrap();
        assert_eq!(a.node, b.node);
        let bits = |s: &Stencils| s.weight.iter().map(|w| w.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a), bits(&b));
        let mut f1 = vec![[0.0; 2]; d.nx * d.ny];
        let mut f2 = f1.clone();
        spread(&a, &forces, &mut f1);
        spread(&b, &forces, &mut f2);
        assert!(f1
            .iter()
            .zip(&f2)
            .all(|(x, y)| x[0].to_bits() == y[0].to_bits() && x[1].to_bits() == y[1].to_bits()));
    }
}

#[test]
fn a_point_with_no_fluid_node_is_a_typed_error() {
    let mut d = walls(12, 12);
    d.solid.iter_mut().for_each(|s| *s = true);
    for k in KERNELS {
        match build_stencils(k, &[[5.5, 5.5]], &d) {
            Err(IbError::NoFluidNodes { point: 0, .. }) => {}
            other => panic!("{k:?}: {other:?}"),
        }
    }
    assert!(matches!(
        build_stencils(TransferKernel::Mls, &[[f64::NAN, 1.0]], &walls(8, 8)),
        Err(IbError::NonFinite { point: 0 })
    ));
}

/// The stencils built in blocks on threads are the serial ones, bit for bit, and an
/// error names the point by its index in the whole set.
#[test]
fn parallel_stencils_match_the_serial_ones_bit_for_bit() {
    let d = channel(60, 30);
    let mut rng = rand::rngs::StdRng::seed_from_u64(9);
    // next to the walls too (cut supports, MLS refits there)
    let pts = random_points(&mut rng, 700, [0.0, 0.6], [60.0, 28.9]);
    let bits = |s: &Stencils| s.weight.iter().map(|w| w.to_bits()).collect::<Vec<_>>();
    let threads = |job: &(dyn Fn(usize) + Sync)| {
        std::thread::scope(|s| {
            for id in 0..3 {
                s.spawn(move || job(id));
            }
        })
    };
    for k in KERNELS {
        let a = build_stencils(k, &pts, &d).unwrap();
        let b = build_stencils_parallel(k, &pts, &d, 3, &threads).unwrap();
        assert_eq!(a.start, b.start, "{k:?}");
        assert_eq!(a.node, b.node, "{k:?}");
        assert_eq!(bits(&a), bits(&b), "{k:?}");
    }
    let mut bad = pts.clone();
    bad[500] = [f64::NAN, 3.0];
    assert!(matches!(
        build_stencils_parallel(TransferKernel::Mls, &bad, &d, 3, &threads),
        Err(IbError::NonFinite { point: 500 })
    ));
}

/// With the 4-point weight, MLS equals Peskin's 4-point kernel wherever the support is
/// whole, and differs (refits) only where a wall cuts it.
#[test]
fn mls_is_the_four_point_kernel_away_from_walls() {
    let d = channel(40, 30);
    let mut rng = rand::rngs::StdRng::seed_from_u64(3);
    let inner = random_points(&mut rng, 200, [0.0, 2.0], [40.0, 27.0]);
    let m = build_stencils(TransferKernel::Mls, &inner, &d).unwrap();
    let p = build_stencils(TransferKernel::Peskin4, &inner, &d).unwrap();
    assert_eq!(m.node, p.node);
    let worst = m
        .weight
        .iter()
        .zip(&p.weight)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-15, "{worst:e}");
    // 0.3 dx above the last fluid row (the wall is half a spacing below it)
    let near = [[10.3, 0.3]];
    let m = build_stencils(TransferKernel::Mls, &near, &d).unwrap();
    let p = build_stencils(TransferKernel::Peskin4, &near, &d).unwrap();
    let diff = m
        .weight
        .iter()
        .zip(&p.weight)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(diff > 1e-3, "no refit next to the wall: {diff:e}");
}
