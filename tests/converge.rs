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
