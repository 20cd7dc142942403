//! The stability map: the paper's scene holds and its limit lies above it; a scene
//! beyond what the dynamic coupling holds (Ca = 1e-4) is reported as failing, with a
//! limit below its own stiffness.

use capflow::scene::{self, Overrides};
use capflow::stability::{map, Options};
use std::path::Path;

fn scene(ca: &str) -> scene::Resolved {
    let text = std::fs::read_to_string("cases/paper/ld5.0_rd0.50_one.toml")
        .unwrap()
        .replace("ca = 1e-3", &format!("ca = {ca}"));
    let f = Path::new("stability.toml");
    scene::resolve(
        scene::parse(&text, f).unwrap(),
        f,
        &Overrides {
            l: Some(40),
            until: None,
            ..Overrides::default()
        },
    )
    .unwrap()
}

fn opts() -> Options {
    Options {
        couplings: vec![capflow::membrane::Coupling::Dynamic],
        steps: 300,
        rounds: 3,
        ..Default::default()
    }
}

#[test]
fn papers_scene_holds_below_its_limit() {
    let m = map(&scene("1e-3"), &opts()).unwrap();
    print!("{m}");
    let l = &m.limits[0];
    assert!(l.scene_stable);
    let k = l.k_s_max.unwrap();
    assert!(
        k >= m.k_s && k < 1e4 * m.k_s,
        "k_s limit {k:e}, scene {:e}",
        m.k_s
    );
    assert!(l.k_s_failure.as_deref().unwrap().contains("invariant `"));
    assert!(l.k_b_max.unwrap() >= m.k_b);
}

#[test]
fn a_scene_beyond_the_limit_is_reported_failing() {
    let m = map(&scene("1e-4"), &opts()).unwrap();
    print!("{m}");
    let l = &m.limits[0];
    assert!(
        !l.scene_stable,
        "Ca = 1e-4 at l = 40 fails with the dynamic coupling"
    );
    let k = l.k_s_max.expect("a softer membrane holds");
    assert!(
        k < m.k_s,
        "limit {k:e} must lie below the scene's k_s {:e}",
        m.k_s
    );
}
