//! The accuracy-against-cost study: errors against the finest run fall as the lattice
//! is refined, and f32 (shifted populations) keeps the f64 answer to many digits.

use capflow::backend::{BackendKind, Precision};

#[test]
fn error_falls_with_resolution_and_f32_tracks_f64() {
    let s = capflow::converge::run(
        None,
        &[30, 40, 60],
        &[Precision::F32, Precision::F64],
        0.5,
        BackendKind::Cpu,
        2,
    )
    .unwrap();
    print!("{s}");
    let last = s.rows.last().unwrap();
    assert_eq!(
        (last.l, last.precision, last.l2),
        (60, Precision::F64, None),
        "the reference is the finest f64 run, last"
    );
    let err = |l: usize, p: Precision| {
        s.rows
            .iter()
            .find(|r| r.l == l && r.precision == p)
            .unwrap()
            .l2
            .unwrap()
    };
    let (e30, e40) = (err(30, Precision::F64), err(40, Precision::F64));
    assert!(
        e30 > 1.2 * e40 && e40 > 0.0,
        "rms error should fall with resolution: l=30 {e30:e}, l=40 {e40:e}"
    );
    // f32 against the f64 reference at the same l: far below the discretisation error.
    let f32_60 = err(60, Precision::F32);
    assert!(
        f32_60 < 1e-3 * e40,
        "f32 at l = 60 differs from f64 by {f32_60:e} (discretisation error {e40:e})"
    );
}

#[test]
fn capsule_scene_compares_capsule_observables_and_reports_orders() {
    use capflow::converge::{sweep, Sweep};
    // The paper scene in its older layout (L_c = 5 d, start at 1 d): with the inferred
    // start at 0.5 d the capsule sits 4 nodes from the Zou-He inlet at l = 40, and the
    // three-finest field order at t* = 0.2 reads 3.8 (the inlet's start-up, not the
    // bulk's convergence, dominates).
    let text = std::fs::read_to_string("cases/paper/ld5.0_rd0.50_one.toml")
        .unwrap()
        .replace("lc_over_d = 6.16", "lc_over_d = 5.0")
        .replace("center = [0.5, 0.0]", "center = [1.0, 0.0]");
    let file = std::env::temp_dir().join(format!("capflow-converge-{}.toml", std::process::id()));
    std::fs::write(&file, text).unwrap();
    let s = sweep(&Sweep {
        scene: Some(file.clone()),
        ls: vec![40, 50, 60],
        ds: Vec::new(),
        precisions: vec![Precision::F64],
        taus: vec![],
        collisions: vec![],
        couplings: vec![],
        kernels: vec![],
        until: 0.2,
        samples: 4,
        kind: BackendKind::Cpu,
        threads: 2,
    })
    .unwrap();
    print!("{s}");
    assert_eq!(s.samples.len(), 5, "t* samples 0, 0.05, ..., 0.2");
    let last = s.rows.last().unwrap();
    assert!(last.reference && last.l == 60 && last.capsules.is_none());
    let caps = |l: usize| {
        let r = s.rows.iter().find(|r| r.l == l).unwrap();
        assert!(r.failure.is_none(), "l = {l}: {:?}", r.failure);
        assert!(r.wall_s > 0.0 && r.steps > 0 && r.memory_mib > 0.0);
        r.capsules.unwrap()
    };
    let (c40, c50) = (caps(40), caps(50));
    for j in 0..4 {
        let (m40, r40) = c40.get(j);
        let (_, r50) = c50.get(j);
        assert!(
            m40 >= r40 && r40 > 0.0,
            "observable {j}: max {m40:e} rms {r40:e}"
        );
        if j < 2 {
            // the centre's position and speed converge monotonically here
            assert!(r40 > r50, "observable {j}: l=40 {r40:e}, l=50 {r50:e}");
        }
    }
    let o = &s.orders[0];
    assert_eq!(o.ls, [40, 50, 60]);
    let p = o.field.expect("field order");
    assert!((1.0..3.0).contains(&p), "field order {p}");
    let tmp = std::env::temp_dir().join(format!("capflow-converge-{}", std::process::id()));
    let files = capflow::converge::report::write_plots(&s, &tmp).unwrap();
    assert_eq!(
        files.len(),
        6,
        "field, x_cm and stretch plots, PNG and SVG: {files:?}"
    );
    std::fs::remove_dir_all(&tmp).ok();
}
