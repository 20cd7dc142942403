//! Scene parsing and validation: each bad input gives its own error naming the key.

use crate::support::try_resolve;
use capflow::scene::{self, Overrides};
use std::path::Path;

fn err(text: &str) -> String {
    match try_resolve(text) {
        Ok(_) => panic!("scene was accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

const EXP: &str = "[geometry]\ntype = \"expansion\"\nl = 100\nl_over_d = 5.0\n[flow]\nre = 0.1\n[run]\nuntil = 1.0\n";

#[test]
fn default_scene_resolves_with_the_paper_layout() {
    let r = scene::default_scene(&Overrides::default()).unwrap();
    let e = r.expansion.unwrap();
    assert_eq!(
        (r.domain.nx, r.domain.ny, e.d, e.lc, e.channel_y0),
        (300, 100, 20, 100, 40)
    );
    assert!((r.units.u_ref - 0.1 / 6.0 / 20.0).abs() < 1e-15);
    // channel rows fluid, rows outside solid up to L_c, reservoir fluid
    assert!(!r.domain.solid[r.domain.idx(0, 40)] && !r.domain.solid[r.domain.idx(0, 59)]);
    assert!(r.domain.solid[r.domain.idx(0, 39)] && r.domain.solid[r.domain.idx(99, 60)]);
    assert!(!r.domain.solid[r.domain.idx(100, 0)]);
}

#[test]
fn channel_width_is_rounded_symmetric() {
    // l = 101, l/d = 2.5 -> d_exact = 40.4: parity of l forces 41
    let r = try_resolve(&EXP.replace("l = 100", "l = 101").replace("5.0", "2.5")).unwrap();
    let e = r.expansion.unwrap();
    assert_eq!(e.d % 2, 1);
    assert_eq!(e.channel_y0 * 2 + e.d, 101);
}

#[test]
fn l_override_keeps_groups() {
    let f = Path::new("t.toml");
    let r = scene::resolve(
        scene::parse(EXP, f).unwrap(),
        f,
        &Overrides {
            l: Some(50),
            until: None,
            ..Overrides::default()
        },
    )
    .unwrap();
    assert_eq!(r.expansion.unwrap().d, 10);
    // Re kept: u_max d / nu = 0.1
    assert!((r.units.u_ref * 10.0 / (1.0 / 6.0) - 0.1).abs() < 1e-12);
}

#[test]
fn malformed_toml() {
    let e = err("[geometry\ntype = 1");
    assert!(e.contains("test.toml") && e.contains("line 1"), "{e}");
}

#[test]
fn unknown_key_is_named() {
    let e = err(&EXP.replace("re = 0.1", "re = 0.1\nviscosity = 2.0"));
    assert!(e.contains("viscosity"), "{e}");
    let e = err(&EXP.replace("l = 100", "l = 100\nwidth = 3"));
    assert!(e.contains("width"), "{e}");
}

#[test]
fn unknown_key_in_boundary_is_named() {
    let e = err("[geometry]\ntype=\"box\"\nnx=10\nny=10\n[boundaries]\nleft={type=\"wall\", speed=1}\nright={type=\"wall\"}\nbottom={type=\"wall\"}\ntop={type=\"wall\"}\n[flow]\nu_ref=0.1\n[run]\nsteps=1\n");
    assert!(e.contains("speed"), "{e}");
}

#[test]
fn missing_key_is_named() {
    let e = err(&EXP.replace("l_over_d = 5.0\n", ""));
    assert!(e.contains("l_over_d"), "{e}");
    let e = err(&EXP.replace("re = 0.1\n", ""));
    assert!(e.contains("flow.re"), "{e}");
}

#[test]
fn tau_at_or_below_half() {
    let e = err(&EXP.replace("re = 0.1", "re = 0.1\ntau = 0.5"));
    assert!(e.contains("flow.tau") && e.contains("1/2"), "{e}");
}

#[test]
fn mach_above_limit() {
    let e = err(&EXP.replace("re = 0.1", "re = 2000.0"));
    assert!(e.contains("Mach") && e.contains("flow.re"), "{e}");
}

#[test]
fn channel_too_narrow() {
    let e = err(&EXP.replace("l = 100", "l = 20"));
    assert!(e.contains("geometry.l") && e.contains("nodes wide"), "{e}");
}

#[test]
fn obstacle_outside_domain() {
    let e = err("[geometry]\ntype=\"box\"\nnx=50\nny=20\n[[geometry.obstacles]]\ntype=\"circle\"\ncx=48.0\ncy=10.0\nr=5.0\n[boundaries]\nleft={type=\"velocity\", u_max=0.05, profile=\"uniform\"}\nright={type=\"convective\"}\nbottom={type=\"wall\"}\ntop={type=\"wall\"}\n[run]\nsteps=10\n");
    assert!(
        e.contains("geometry.obstacles[0]") && e.contains("outside"),
        "{e}"
    );
}

#[test]
fn unpaired_periodic() {
    let e = err("[geometry]\ntype=\"box\"\nnx=10\nny=10\n[boundaries]\nleft={type=\"periodic\"}\nright={type=\"wall\"}\nbottom={type=\"wall\"}\ntop={type=\"moving_wall\", speed=0.1}\n[run]\nsteps=1\n");
    assert!(
        e.contains("boundaries.left") && e.contains("periodic"),
        "{e}"
    );
}

#[test]
fn every_shipped_scene_resolves() {
    let mut n = 0;
    for dir in ["cases", "cases/paper"] {
        for entry in std::fs::read_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join(dir)).unwrap() {
            let p = entry.unwrap().path();
            if p.extension().is_some_and(|e| e == "toml") {
                scene::load(&p, &Overrides::default()).unwrap_or_else(|e| panic!("{e}"));
                n += 1;
            }
        }
    }
    assert!(n >= 1);
}

const CAPS: &str =
    "\n[capsules]\nca = 1e-3\n[[capsules.list]]\nr_over_d = 0.5\ncenter = [1.0, 0.0]\ncount = 3\n";

#[test]
fn paper_train_is_placed_and_numbered_left_to_right() {
    let r = try_resolve(&format!("{EXP}{CAPS}")).unwrap();
    let c = r.capsules.unwrap();
    assert_eq!(c.capsules.len(), 3);
    let d = r.expansion.unwrap().d as f64;
    for (k, cap) in c.capsules.iter().enumerate() {
        let cx = cap.x.iter().map(|p| p[0]).sum::<f64>() / cap.nv() as f64;
        assert!(
            (cx - (k + 1) as f64 * d).abs() < 1e-9,
            "capsule {k} at {cx}"
        );
    }
    // k_s = nu u_max / Ca
    assert!((c.params.k_s - (1.0 / 6.0) * r.units.u_ref / 1e-3).abs() < 1e-15);
    assert_eq!(c.diameters, vec![0.5 * d; 3]);
}

#[test]
fn overlapping_capsules_are_refused() {
    let e = err(&format!(
        "{EXP}{}",
        CAPS.replace("count = 3", "count = 2\nspacing = 0.4")
    ));
    assert!(
        e.contains("capsules.list[0]") && e.contains("overlaps capsules.list[0]"),
        "{e}"
    );
}

#[test]
fn capsule_overlapping_a_wall_is_refused() {
    let e = err(&format!(
        "{EXP}{}",
        CAPS.replace("center = [1.0, 0.0]", "center = [1.0, 0.3]")
    ));
    assert!(
        e.contains("capsules.list[0]") && e.contains("overlaps the solid node"),
        "{e}"
    );
    // against the domain's top wall in the reservoir
    let e = err(&format!(
        "{EXP}{}",
        CAPS.replace("center = [1.0, 0.0]", "center = [8.0, 2.3]")
            .replace("count = 3", "count = 1")
    ));
    assert!(e.contains("overlaps a wall"), "{e}");
    // in the reservoir, against the step's solid face
    let e = err(&format!(
        "{EXP}{}",
        CAPS.replace("center = [1.0, 0.0]", "center = [5.2, 0.6]")
            .replace("count = 3", "count = 1")
    ));
    assert!(e.contains("overlaps the solid node"), "{e}");
}

#[test]
fn capsule_keys_are_checked() {
    let e = err(&format!(
        "{EXP}{}",
        CAPS.replace("ca = 1e-3", "ca = 1e-3\nstiffness = 2")
    ));
    assert!(e.contains("stiffness"), "{e}");
    let e = err(&format!("{EXP}{}", CAPS.replace("ca = 1e-3", "ca = -1.0")));
    assert!(e.contains("capsules.ca"), "{e}");
}

/// Every scene in cases/ survives the TOML form a checkpoint stores: it parses back
/// to the same scene, so a resumed run resolves the same problem (and hash).
#[test]
fn every_case_round_trips_through_the_checkpoint_form() {
    let mut n = 0;
    let mut dirs = vec![std::path::PathBuf::from("cases")];
    while let Some(d) = dirs.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                dirs.push(p);
            } else if p.extension().is_some_and(|x| x == "toml") {
                let text = std::fs::read_to_string(&p).unwrap();
                let s = capflow::scene::parse(&text, &p).unwrap();
                let t = capflow::scene::scene_toml(&s);
                let back = capflow::scene::parse(&t, &p).unwrap_or_else(|e| panic!("{e}\n{t}"));
                assert_eq!(back, s, "{}", p.display());
                assert_eq!(
                    capflow::scene::scene_hash(&back),
                    capflow::scene::scene_hash(&s)
                );
                n += 1;
            }
        }
    }
    assert!(n > 30, "{n} scenes");
}
