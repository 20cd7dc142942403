//! The scene keys of the optional effects: `[flow] collision / magic` and the
//! `[capsules]` bending form, hydrodynamic probes, probe distance and repulsion, with
//! their defaults and the refusal of bad values by key.

use crate::support::try_resolve;
use capflow::lattice::{CollisionKind, MAGIC_EXACT_WALL};
use capflow::membrane::BendingForm;

const BASE: &str = "[geometry]\ntype = \"expansion\"\nl = 60\nl_over_d = 5.0\n\
    [flow]\nre = 0.1\nFLOW\n[run]\nuntil = 0.1\n\
    [capsules]\nca = 1e-3\nCAPS\n[[capsules.list]]\nr_over_d = 0.5\ncenter = [1.0, 0.0]\n";

fn scene(flow: &str, caps: &str) -> String {
    BASE.replace("FLOW", flow).replace("CAPS", caps)
}

#[test]
fn defaults_are_the_papers() {
    let r = try_resolve(&scene("", "")).unwrap();
    assert_eq!(r.domain.collision.kind, CollisionKind::Bgk);
    assert_eq!(r.domain.collision.magic, MAGIC_EXACT_WALL);
    let p = r.capsules.unwrap().params;
    assert_eq!(p.bending, BendingForm::Gradient);
    assert!(p.hydrodynamic);
    assert_eq!(
        (p.probe_distance, p.repulsion_strength, p.repulsion_cutoff),
        (1.2, 1e-4, 2.0)
    );
}

#[test]
fn every_key_reaches_the_domain_and_the_membrane() {
    let r = try_resolve(&scene(
        "tau = 2.0\ncollision = \"trt\"\nmagic = 0.25",
        "bending = \"paper\"\nhydrodynamic_probes = false\nprobe_distance = 1.5\n\
         repulsion_strength = 0.0\nrepulsion_cutoff = 3.0",
    ))
    .unwrap();
    assert_eq!(r.domain.collision.kind, CollisionKind::Trt);
    assert_eq!(r.domain.collision.magic, 0.25);
    assert_eq!(r.domain.tau, 2.0);
    assert!(r.unit_table().to_string().contains("trt (magic 0.25)"));
    let p = r.capsules.unwrap().params;
    assert_eq!(p.bending, BendingForm::Paper);
    assert!(!p.hydrodynamic);
    assert_eq!(
        (p.probe_distance, p.repulsion_strength, p.repulsion_cutoff),
        (1.5, 0.0, 3.0)
    );
}

#[test]
fn bad_values_are_refused_by_key() {
    for (flow, caps, key) in [
        ("collision = \"mrt\"", "", "collision"),
        ("magic = -1.0", "", "flow.magic"),
        ("", "bending = \"spline\"", "bending"),
        ("", "probe_distance = 0.0", "capsules.probe_distance"),
        (
            "",
            "repulsion_strength = -1e-4",
            "capsules.repulsion_strength",
        ),
        ("", "repulsion_cutoff = 0.0", "capsules.repulsion_cutoff"),
        ("", "hydrodynamic_probes = 1", "hydrodynamic_probes"),
    ] {
        let e = try_resolve(&scene(flow, caps)).err().map(|e| e.to_string());
        let e = e.unwrap_or_else(|| panic!("accepted: {flow} {caps}"));
        assert!(
            e.contains(key),
            "error for {flow}{caps} does not name {key}: {e}"
        );
    }
}
