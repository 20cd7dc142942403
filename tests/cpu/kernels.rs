//! Unit tests of the CPU kernels, each on one step of random, non-trivial input:
//! collision operator, bulk pull, periodic wrap, bounce-back, moving wall, Zou-He
//! velocity and pressure, zero gradient, convective, fields, spread, interpolate,
//! thread-count invariance and state round trip.

use crate::support::cpu::*;
use capflow::backend::cpu::CpuBackend;
use capflow::backend::plan::{resolve, Plan, Source};
use capflow::backend::testing::{
    collide_cell, spread, stream_collide, stream_node, Collision, Forcing, MODE_UNIFORM,
};
use capflow::backend::Backend;
use capflow::domain::{Domain, EdgeBc, Profile, Side};
use capflow::ib::Stencils;
use capflow::lattice::{collide_shifted, equilibrium, guo, moments_shifted, E, OPP, Q, W};
use rand::Rng;

fn forcing(body: [f64; 2]) -> Forcing<'static, f64> {
    Forcing { body, field: None }
}

/// The textbook BGK step with Guo forcing on shifted populations, from its parts
/// (moments with the half-force, the second-order equilibrium, Guo's source):
/// `g - (g - g_eq) / tau + S`, written apart from the cell operator the kernels run.
fn bgk_guo_from_parts(g: &[f64; Q], tau: f64, force: [f64; 2]) -> [f64; Q] {
    let (drho, u) = moments_shifted(g, force);
    let eq = equilibrium(drho, u);
    let s = guo(tau, u, force);
    std::array::from_fn(|i| g[i] - (g[i] - eq[i]) / tau + s[i])
}

#[test]
fn collide_cell_is_bgk_with_guo_forcing() {
    let mut r = rng(1);
    for case in 0..200 {
        let g: [f64; Q] = std::array::from_fn(|_| r.gen_range(-0.02..0.02));
        let f = [r.gen_range(-1e-3..1e-3), r.gen_range(-1e-3..1e-3)];
        let tau = r.gen_range(0.51..2.0);
        let want = bgk_guo_from_parts(&g, tau, f);
        let uniform = collide_cell::<f64, MODE_UNIFORM>(&g, &Collision::new(tau, f), f);
        let field = collide_shifted(&g, tau, f);
        for i in 0..Q {
            // the same sums in another order: a few ulp of the O(1e-2) values
            for (form, got) in [("uniform", uniform[i]), ("field", field[i])] {
                assert!(
                    (want[i] - got).abs() < 1e-15,
                    "case {case} direction {i} ({form} force): {got} vs {}",
                    want[i]
                );
            }
        }
    }
}

#[test]
fn bulk_pull_matches_a_naive_loop() {
    let d = periodic_box(23, 17, 0.7);
    let nodes = d.nx * d.ny;
    let plan = Plan::<f64>::new(&d);
    let src = random_state(&d, 2, 0.05);
    let mut dst = vec![0.0; Q * nodes];
    let f = [1e-4, -2e-4];
    let mut r = rng(3);
    let field: Vec<f64> = (0..2 * nodes).map(|_| r.gen_range(-1e-3..1e-3)).collect();
    stream_collide(&plan, &src, &mut dst, &Collision::new(0.7, f), Some(&field));
    let mut count = 0;
    for s in &plan.spans {
        for n in s.start..s.start + s.len {
            let g: [f64; Q] = std::array::from_fn(|i| {
                let (x, y) = (
                    (n % d.nx) as i64 - E[i][0] as i64,
                    (n / d.nx) as i64 - E[i][1] as i64,
                );
                src[i * nodes + (y as usize) * d.nx + x as usize]
            });
            let want = collide_shifted(&g, 0.7, [f[0] + field[2 * n], f[1] + field[2 * n + 1]]);
            for i in 0..Q {
                let got = dst[i * nodes + n];
                assert!(
                    (got - want[i]).abs() < 1e-15,
                    "node {n} direction {i}: {got} vs {}",
                    want[i]
                );
            }
            count += 1;
        }
    }
    assert_eq!(
        count,
        (d.nx - 2) * (d.ny - 2),
        "bulk nodes of a periodic box"
    );
}

#[test]
fn periodic_box_equals_the_same_state_tiled_three_times() {
    let (nx, ny) = (13, 9);
    let small = periodic_box(nx, ny, 0.8);
    let big = periodic_box(3 * nx, 3 * ny, 0.8);
    let g = random_state(&small, 4, 0.05);
    let (ns, nb) = (nx * ny, 9 * nx * ny);
    let mut gb = vec![0.0; Q * nb];
    for i in 0..Q {
        for y in 0..3 * ny {
            for x in 0..3 * nx {
                gb[i * nb + y * 3 * nx + x] = g[i * ns + (y % ny) * nx + x % nx];
            }
        }
    }
    let mut a = backend_with::<f64>(&small, 1, &g);
    let mut b = backend_with::<f64>(&big, 2, &gb);
    a.step(7);
    b.step(7);
    let (sa, sb) = (a.save_state(), b.save_state());
    for i in 0..Q {
        for y in 0..ny {
            for x in 0..nx {
                let (va, vb) = (
                    sa.g[i * ns + y * nx + x],
                    sb.g[i * nb + (y + ny) * 3 * nx + x + nx],
                );
                assert!(
                    (va - vb).abs() < 1e-15,
                    "node ({x},{y}) direction {i}: wrapped {va} vs tiled {vb}"
                );
            }
        }
    }
}

/// A 6 x 5 box with a solid node at (2, 2), walls elsewhere as given.
fn small_domain(edges: [EdgeBc; 4]) -> Domain {
    let mut d = Domain::new_box(6, 5, edges, 0.9);
    let s = d.idx(2, 2);
    d.solid[s] = true;
    d
}

#[test]
fn bounce_back_off_solids_walls_and_moving_walls() {
    let d = small_domain([
        EdgeBc::Wall,
        EdgeBc::Wall,
        EdgeBc::Wall,
        EdgeBc::MovingWall { speed: 0.07 },
    ]);
    let nodes = d.nx * d.ny;
    let plan = Plan::<f64>::new(&d);
    let src = random_state(&d, 5, 0.05);
    let mut checked = [0usize; 3];
    for b in &plan.bnodes {
        let g = stream_node(b, &src, nodes, &[], &forcing([0.0; 2]));
        let (x, y) = (b.node % d.nx, b.node / d.nx);
        for i in 0..Q {
            let (sx, sy) = (x as i64 - E[i][0] as i64, y as i64 - E[i][1] as i64);
            let own = src[OPP[i] * nodes + b.node];
            let inside = sx >= 0 && sy >= 0 && sx < d.nx as i64 && sy < d.ny as i64;
            let want = if inside {
                let s = sy as usize * d.nx + sx as usize;
                if d.solid[s] {
                    checked[0] += 1;
                    own
                } else {
                    src[i * nodes + s]
                }
            } else if sx < 0 || sx >= d.nx as i64 {
                checked[1] += 1;
                own // left/right walls come first at the top corners
            } else if sy >= d.ny as i64 {
                checked[2] += 1;
                own + 6.0 * W[i] * E[i][0] as f64 * 0.07
            } else {
                checked[1] += 1;
                own
            };
            assert!(
                (g[i] - want).abs() < 1e-17,
                "node ({x},{y}) direction {i}: {} vs {want}",
                g[i]
            );
        }
    }
    assert!(
        checked.iter().all(|c| *c > 0),
        "every kind of bounce seen: {checked:?}"
    );
    // the moving wall puts tangential momentum in: a fluid at rest under the lid
    let mut b = CpuBackend::<f64>::new(&d, 1);
    b.step(1);
    let f = b.fields();
    let top = d.idx(3, d.ny - 1);
    assert!(
        f.ux[top] > 1e-3,
        "top node ux = {} after one step under a moving lid",
        f.ux[top]
    );
}

fn inlet_domain(left: EdgeBc, right: EdgeBc) -> Domain {
    Domain::new_box(7, 9, [left, right, EdgeBc::Wall, EdgeBc::Wall], 0.8)
}

#[test]
fn zou_he_velocity_reproduces_the_prescribed_velocity_at_every_node() {
    let d = inlet_domain(
        EdgeBc::Velocity {
            u_max: 0.04,
            profile: Profile::Parabolic,
        },
        EdgeBc::Velocity {
            u_max: -0.03,
            profile: Profile::Uniform,
        },
    );
    let nodes = d.nx * d.ny;
    let plan = Plan::<f64>::new(&d);
    let src = random_state(&d, 6, 0.05);
    let mut seen = 0;
    for b in &plan.bnodes {
        let (x, y) = (b.node % d.nx, b.node / d.nx);
        let side = match x {
            0 => Side::Left,
            x if x == d.nx - 1 => Side::Right,
            _ => continue,
        };
        let g = stream_node(b, &src, nodes, &[], &forcing([0.0; 2]));
        let (_, u) = moments_shifted(&g, [0.0; 2]);
        let un = d.inlet_speed(side, y) * side.inward()[0] as f64;
        assert!(
            (u[0] - un).abs() < 1e-15,
            "{side:?} node y={y}: ux {} vs prescribed {un}",
            u[0]
        );
        assert!(
            u[1].abs() < 1e-15,
            "{side:?} node y={y}: uy {} should be 0",
            u[1]
        );
        seen += 1;
    }
    assert_eq!(seen, 2 * d.ny);
}

#[test]
fn zou_he_pressure_reproduces_the_prescribed_density() {
    let d = inlet_domain(
        EdgeBc::Pressure { rho: 1.002 },
        EdgeBc::Pressure { rho: 0.997 },
    );
    let nodes = d.nx * d.ny;
    let plan = Plan::<f64>::new(&d);
    let src = random_state(&d, 7, 0.05);
    for b in &plan.bnodes {
        let (x, y) = (b.node % d.nx, b.node / d.nx);
        if x != 0 && x != d.nx - 1 {
            continue;
        }
        let g = stream_node(b, &src, nodes, &[], &forcing([0.0; 2]));
        let (drho, u) = moments_shifted(&g, [0.0; 2]);
        let want = if x == 0 { 0.002 } else { -0.003 };
        assert!(
            (drho - want).abs() < 1e-15,
            "node ({x},{y}): drho {drho} vs {want}"
        );
        assert!(u[1].abs() < 1e-15, "node ({x},{y}): uy {}", u[1]);
    }
}

#[test]
fn zero_gradient_and_convective_rules() {
    let d = inlet_domain(EdgeBc::ZeroGradient, EdgeBc::Convective);
    let nodes = d.nx * d.ny;
    let plan = Plan::<f64>::new(&d);
    let mut src = random_state(&d, 8, 0.05);
    // give the fluid an outflow so that the convective speed is non-zero
    let mut r = rng(9);
    for n in 0..nodes {
        let eq = equilibrium(0.0, [0.1 + r.gen_range(0.0..0.05), 0.0]);
        for i in 0..Q {
            src[i * nodes + n] += eq[i];
        }
    }
    let conv: Vec<f64> = (0..3 * plan.conv_nodes)
        .map(|_| r.gen_range(-0.01..0.01))
        .collect();
    assert_eq!(plan.conv_nodes, d.ny);
    let pull = |x: usize, y: usize, i: usize| match resolve(&d, x, y, i) {
        Source::Node(s) => src[i * nodes + s],
        Source::Bounce(dl) => src[OPP[i] * nodes + y * d.nx + x] + dl,
        Source::Unknown(_) => src[i * nodes + y * d.nx + x],
    };
    for b in &plan.bnodes {
        let (x, y) = (b.node % d.nx, b.node / d.nx);
        let g = stream_node(b, &src, nodes, &conv, &forcing([0.0; 2]));
        if x == 0 {
            for i in [1, 5, 8] {
                assert!(
                    (g[i] - pull(1, y, i)).abs() < 1e-17,
                    "zero gradient ({x},{y}) dir {i}"
                );
            }
        } else if x == d.nx - 1 {
            let m = y * d.nx + x - 1;
            let gi: [f64; Q] = std::array::from_fn(|i| src[i * nodes + m]);
            let (_, u) = moments_shifted(&gi, [0.0; 2]);
            assert!(u[0] > 0.05);
            for (j, i) in [3, 6, 7].into_iter().enumerate() {
                let want = (conv[3 * y + j] + u[0] * pull(x - 1, y, i)) / (1.0 + u[0]);
                assert!(
                    (g[i] - want).abs() < 1e-16,
                    "convective ({x},{y}) dir {i}: {} vs {want}",
                    g[i]
                );
            }
        }
    }
}

#[test]
fn zero_gradient_at_a_corner_of_two_open_edges_copies_the_inner_source() {
    let d = Domain::new_box(
        6,
        5,
        [
            EdgeBc::ZeroGradient,
            EdgeBc::Wall,
            EdgeBc::ZeroGradient,
            EdgeBc::Wall,
        ],
        0.8,
    );
    let nodes = d.nx * d.ny;
    let plan = Plan::<f64>::new(&d);
    let src = random_state(&d, 12, 0.05);
    let b = &plan.bnodes[plan.find_bnode(0).unwrap()];
    let g = stream_node(b, &src, nodes, &[], &forcing([0.0; 2]));
    // left owns 1, 5, 8 (5 crosses both edges); bottom gets 2, 6
    let inner_l = 1; // (1, 0): its pull of 5 leaves through the bottom, so src_5(1, 0)
    assert_eq!(g[5], src[5 * nodes + inner_l], "corner direction 5");
    assert_eq!(g[1], src[nodes], "direction 1 from (0, 0) itself");
    assert_eq!(
        g[8],
        src[8 * nodes + d.idx(0, 1)],
        "direction 8 from (0, 1)"
    );
    let inner_b = d.idx(0, 1); // (0, 1): its pull of 6 comes from (1, 0)
    assert_eq!(g[2], src[2 * nodes], "direction 2 from (0, 0) itself");
    assert_eq!(g[6], src[6 * nodes + 1], "direction 6 pulled at {inner_b}");
}

#[test]
fn fields_are_the_moments_of_the_streamed_populations() {
    let mut d = small_domain([
        EdgeBc::Velocity {
            u_max: 0.02,
            profile: Profile::Parabolic,
        },
        EdgeBc::Convective,
        EdgeBc::Wall,
        EdgeBc::Wall,
    ]);
    d.body_force = [1e-4, 0.0];
    let g = random_state(&d, 10, 0.03);
    let mut b = backend_with::<f64>(&d, 1, &g);
    let f = b.fields();
    let plan = Plan::<f64>::new(&d);
    let nodes = d.nx * d.ny;
    let conv = b.save_state().extra;
    for n in 0..nodes {
        if d.solid[n] {
            assert_eq!(
                (f.drho[n], f.ux[n], f.uy[n]),
                (0.0, 0.0, 0.0),
                "solid node {n}"
            );
            continue;
        }
        let s = match plan.find_bnode(n) {
            Some(k) => stream_node(&plan.bnodes[k], &g, nodes, &conv, &forcing(d.body_force)),
            None => std::array::from_fn(|i| {
                g[((i * nodes + n) as i64 - (E[i][0] as i64 + E[i][1] as i64 * d.nx as i64))
                    as usize]
            }),
        };
        let (dr, u) = moments_shifted(&s, d.body_force);
        assert!(
            (f.drho[n] - dr).abs() < 1e-16
                && (f.ux[n] - u[0]).abs() < 1e-16
                && (f.uy[n] - u[1]).abs() < 1e-16,
            "node {n}"
        );
    }
    // fields must not advance the convective history
    assert_eq!(b.save_state().extra, conv);
}

fn stencils(pts: &[Vec<(u32, f64)>]) -> Stencils {
    let mut s = Stencils {
        start: vec![0],
        ..Default::default()
    };
    for p in pts {
        for (n, w) in p {
            s.node.push(*n);
            s.weight.push(*w);
        }
        s.start.push(s.node.len() as u32);
    }
    s
}

#[test]
fn spread_is_deterministic_and_touches_only_stencil_nodes() {
    let nodes = 100;
    let st = stencils(&[vec![(3, 0.25), (4, 0.75)], vec![(4, 0.5), (50, 0.5)]]);
    let forces = [[1.0, -2.0], [0.3, 0.1]];
    let mut f = vec![0.0f32; 2 * nodes];
    let prev = spread(&mut f, &[], &st, &forces);
    assert_eq!(f[2 * 3], 0.25);
    assert_eq!(f[2 * 4], 0.75 + 0.15);
    assert_eq!(f[2 * 50 + 1], 0.05);
    assert_eq!(f.iter().filter(|v| **v != 0.0).count(), 6);
    let mut f2 = vec![0.0f32; 2 * nodes];
    spread(&mut f2, &[], &st, &forces);
    assert_eq!(f, f2, "same input, same bits");
    let st2 = stencils(&[vec![(7, 1.0)]]);
    spread(&mut f, &prev, &st2, &[[2.0, 0.0]]);
    assert_eq!(
        f.iter().filter(|v| **v != 0.0).count(),
        1,
        "previous stencil cleared"
    );
    assert_eq!(f[14], 2.0);
}

#[test]
fn marker_forces_act_on_the_fluid_like_a_body_force() {
    // a force spread on every node equals the same uniform body force
    let mut d = periodic_box(16, 12, 0.8);
    let nodes = d.nx * d.ny;
    let fb = [2e-5, -1e-5];
    let mut a = CpuBackend::<f64>::new(&d, 2);
    let st = stencils(
        &(0..nodes as u32)
            .map(|n| vec![(n, 1.0)])
            .collect::<Vec<_>>(),
    );
    a.set_marker_forces(&st, &vec![fb; nodes]);
    d.body_force = fb;
    let mut b = CpuBackend::<f64>::new(&d, 2);
    a.step(20);
    b.step(20);
    let (fa, fbf) = (a.fields(), b.fields());
    for n in 0..nodes {
        assert!(
            (fa.ux[n] - fbf.ux[n]).abs() < 1e-17 && (fa.uy[n] - fbf.uy[n]).abs() < 1e-17,
            "node {n}"
        );
    }
    assert!(
        (fa.ux[0] - 20.5 * fb[0]).abs() < 1e-15,
        "ux {} after 20 steps",
        fa.ux[0]
    );
}

#[test]
fn interpolate_weights_nodes_and_skips_solids() {
    let mut d = periodic_box(10, 10, 0.8);
    let u0 = [0.01, -0.02];
    d.init_u = Some(vec![u0; 100]);
    d.init_drho = Some((0..100).map(|n| 1e-3 * n as f64).collect());
    let mut b = CpuBackend::<f64>::new(&d, 1);
    let st = stencils(&[vec![(11, 0.5), (12, 0.5)], vec![(55, 1.0)]]);
    let p = b.interpolate(&st);
    let f = b.fields();
    assert!((p[0].u[0] - 0.5 * (f.ux[11] + f.ux[12])).abs() < 1e-15);
    assert!((p[0].drho - 0.5 * (f.drho[11] + f.drho[12])).abs() < 1e-15);
    assert!((p[1].drho - f.drho[55]).abs() < 1e-15);
    assert!((p[1].u[0] - f.ux[55]).abs() < 1e-15 && (p[1].u[1] - f.uy[55]).abs() < 1e-15);
    // a solid node contributes nothing
    d.solid[12] = true;
    let mut b = CpuBackend::<f64>::new(&d, 1);
    let p = b.interpolate(&st);
    let f = b.fields();
    assert!(
        (p[0].drho - 0.5 * f.drho[11]).abs() < 1e-15,
        "solid node 12 contributed"
    );
}

#[test]
fn thread_count_does_not_change_a_bit_and_state_round_trips() {
    let mut d = small_domain([
        EdgeBc::Velocity {
            u_max: 0.03,
            profile: Profile::Parabolic,
        },
        EdgeBc::Convective,
        EdgeBc::Wall,
        EdgeBc::MovingWall { speed: 0.01 },
    ]);
    d = Domain {
        nx: 60,
        ny: 40,
        solid: vec![false; 2400],
        ..d
    };
    for y in 0..15 {
        for x in 0..20 {
            d.solid[y * 60 + x] = true;
        }
    }
    d.body_force = [1e-6, 0.0];
    let g = random_state(&d, 11, 0.02);
    let mut one = backend_with::<f32>(&d, 1, &g);
    let mut two = backend_with::<f32>(&d, 2, &g);
    let mut three = backend_with::<f32>(&d, 3, &g);
    let mut nt = backend_with::<f32>(&d, 2, &g);
    nt.set_nontemporal(true);
    one.set_nontemporal(false);
    nt.step(30);
    one.step(30);
    for _ in 0..3 {
        two.step(10);
    }
    three.step(30);
    let (s1, s2, s3) = (one.save_state(), two.save_state(), three.save_state());
    assert!(s1 == s2 && s1 == s3, "1, 2 and 3 threads differ");
    assert!(s1 == nt.save_state(), "streaming stores change the result");
    // many short steps with more threads than cores and chunks of one row
    let mut many = backend_with::<f32>(&d, 4, &g);
    many.set_chunks(40);
    for _ in 0..6 {
        many.step(5);
    }
    assert!(s1 == many.save_state(), "4 threads, 40 chunks differ");
    let mut back = CpuBackend::<f32>::new(&d, 2);
    back.load_state(&s1);
    assert_eq!(back.save_state(), s1);
    back.step(5);
    one.step(5);
    assert_eq!(back.save_state(), one.save_state());
}

#[test]
fn reference_step_equals_the_backend_step() {
    use capflow::backend::testing::reference_step;
    let mut d = Domain::new_box(
        50,
        30,
        [
            EdgeBc::Velocity {
                u_max: 0.03,
                profile: Profile::Parabolic,
            },
            EdgeBc::Convective,
            EdgeBc::Wall,
            EdgeBc::MovingWall { speed: 0.02 },
        ],
        0.75,
    );
    for y in 10..20 {
        d.solid[y * 50 + 20] = true;
    }
    d.body_force = [1e-5, 2e-6];
    let g = random_state(&d, 13, 0.03);
    let mut b = backend_with::<f64>(&d, 2, &g);
    let s0 = b.save_state();
    b.step(1);
    let plan = Plan::<f64>::new(&d);
    let mut dst = vec![0.0; g.len()];
    let mut conv = s0.extra.clone();
    let cp = Collision::new(d.tau, d.body_force);
    reference_step(&plan, &g, &mut dst, &s0.extra, &mut conv, &cp, None);
    let s1 = b.save_state();
    assert_eq!(s1.g, dst, "populations after one step");
    assert_eq!(s1.extra, conv, "convective history after one step");
    assert_ne!(conv, s0.extra, "convective history advanced");
}
