//! The paper's channel-to-reservoir expansion at small size: reaches a steady state in
//! which the mass flux in equals the flux out and the field is mirror-symmetric.

use capflow::backend::cpu::CpuBackend;
use capflow::backend::Backend;
use capflow::domain::Fields;
use capflow::scene::{self, Overrides};
use std::path::Path;

fn expansion(l: usize, l_over_d: f64) -> scene::Resolved {
    let text = format!(
        "[geometry]\ntype = \"expansion\"\nl = {l}\nl_over_d = {l_over_d}\n[flow]\nre = 0.1\n[run]\nuntil = 1.0\n"
    );
    let f = Path::new("expansion-test.toml");
    scene::resolve(scene::parse(&text, f).unwrap(), f, &Overrides::default()).unwrap()
}

/// Mass flux sum rho u_x through column x.
fn flux(r: &scene::Resolved, f: &Fields, x: usize) -> f64 {
    let d = &r.domain;
    (0..d.ny)
        .map(|y| d.idx(x, y))
        .filter(|n| !d.solid[*n])
        .map(|n| (1.0 + f.drho[n]) * f.ux[n])
        .sum()
}

fn run_to_steady(r: &scene::Resolved) -> Fields {
    let mut b = CpuBackend::<f64>::new(&r.domain, 2);
    let mut prev = b.fields();
    for chunk in 0..400 {
        b.step(1000);
        let f = b.fields();
        let change =
            f.ux.iter()
                .zip(&prev.ux)
                .map(|(a, c)| (a - c).abs())
                .fold(0.0, f64::max)
                / r.units.u_ref;
        prev = f;
        // The velocity field converges like the slowest viscous mode (~l^2/nu); the mean
        // density is left free by a velocity inlet with a convective outlet and drifts
        // slowly, so steadiness is judged on the velocity.
        if change < 2e-6 {
            eprintln!(
                "steady after {} steps (max change {change:.2e} u_max per 1000 steps)",
                (chunk + 1) * 1000
            );
            return prev;
        }
    }
    panic!("no steady state after 400000 steps");
}

#[test]
fn expansion_reaches_steady_state_with_flux_balance_and_mirror_symmetry() {
    let r = expansion(40, 5.0);
    let lay = r.expansion.unwrap();
    assert_eq!(lay.d, 8);
    let f = run_to_steady(&r);
    let d = &r.domain;
    let q_in = flux(&r, &f, 0);
    let q_out = flux(&r, &f, d.nx - 1);
    // Every column carries the same flux at steady state (mass conservation).
    let q_mid = flux(&r, &f, lay.lc + 10);
    let rel = ((q_in - q_out) / q_in).abs();
    eprintln!("flux in {q_in:.6e}, mid {q_mid:.6e}, out {q_out:.6e}; relative imbalance {rel:.2e}");
    assert!(
        rel < 1e-4,
        "flux in {q_in:e} vs out {q_out:e}: relative {rel:e}"
    );
    assert!(
        ((q_in - q_mid) / q_in).abs() < 1e-4,
        "flux in {q_in:e} vs reservoir {q_mid:e}"
    );
    // The inflow is the prescribed parabola: flux ~ (2/3) u_max d.
    let ideal = 2.0 / 3.0 * r.units.u_ref * lay.d as f64;
    assert!(
        ((q_in - ideal) / ideal).abs() < 0.05,
        "inlet flux {q_in:e} vs (2/3) u_max d = {ideal:e}"
    );
    // Mirror symmetry about the axis: u_x even, u_y odd, rho even.
    let mut worst: (f64, usize, usize) = (0.0, 0, 0);
    for y in 0..d.ny {
        for x in 0..d.nx {
            let (a, m) = (d.idx(x, y), d.idx(x, d.ny - 1 - y));
            if d.solid[a] {
                assert!(d.solid[m], "solid mask not symmetric at ({x}, {y})");
                continue;
            }
            let e = ((f.ux[a] - f.ux[m]).abs() + (f.uy[a] + f.uy[m]).abs()) / r.units.u_ref
                + (f.drho[a] - f.drho[m]).abs() / (r.units.u_ref * r.units.u_ref);
            if e > worst.0 {
                worst = (e, x, y);
            }
        }
    }
    eprintln!(
        "worst asymmetry {:.2e} at ({}, {})",
        worst.0, worst.1, worst.2
    );
    assert!(
        worst.0 < 1e-8,
        "asymmetry {:.3e} at node ({}, {})",
        worst.0,
        worst.1,
        worst.2
    );
    // A jet leaves the channel: the axis speed in the reservoir falls below the channel's.
    let axis = d.ny / 2;
    assert!(f.ux[d.idx(lay.lc - 5, axis)] > f.ux[d.idx(lay.lc + 3 * lay.d, axis)]);
}
