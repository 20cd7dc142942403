//! The harness of the hard-case suite: a paper scene at reduced size run through the
//! coupled step, tracking the invariants a user needs to trust a run (area drift,
//! perimeter stretch, crossing edges, wall contact, off-axis drift of an on-axis
//! capsule) and stopping at the first membrane failure with its message.
#![allow(dead_code)]

use capflow::backend::{create, BackendKind, Precision};
use capflow::membrane::invariants::self_intersection;
use capflow::scene::{self, Overrides, Resolved};
use std::path::Path;

/// What a hard case did.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The membrane failure that stopped the run, if any.
    pub failure: Option<String>,
    /// t* reached.
    pub t_star: f64,
    /// Largest |A/A0 - 1| over capsules and samples.
    pub area_drift: f64,
    /// |A/A0 - 1| per capsule at each sample: (t*, worst capsule).
    pub area_series: Vec<(f64, f64)>,
    /// Largest |P - P0| / P0.
    pub max_stretch: f64,
    /// A pair of crossing edges was found at a sample.
    pub crossed: bool,
    /// Largest |y_cm - axis| / d over capsules and samples.
    pub off_axis: f64,
    /// Smallest distance of any vertex to a solid node centre minus 1/2 (the wall), dx.
    pub wall_gap: f64,
    /// Largest |rho - 1| in the final fields (inf when not finite).
    pub rho_dev: f64,
    /// Final x_cm/d per capsule.
    pub x_cm: Vec<f64>,
}

/// Resolve scene text at height `l` to time `until`.
pub fn resolve(text: &str, l: usize, until: f64) -> Resolved {
    let f = Path::new("hard_case.toml");
    scene::resolve(
        scene::parse(text, f).unwrap(),
        f,
        &Overrides {
            l: Some(l),
            until: Some(until),
            ..Overrides::default()
        },
    )
    .unwrap()
}

/// A paper-geometry scene (l/d = 5, Re = 0.1) with `caps` as the `[capsules]` body
/// (the list included) and `flow` extra `[flow]` keys.
pub fn paper(flow: &str, caps: &str) -> String {
    format!(
        "[geometry]\ntype = \"expansion\"\nl = 100\nl_over_d = 5.0\n\
         [flow]\nre = 0.1\n{flow}\n[run]\nuntil = 1.0\n[capsules]\n{caps}\n"
    )
}

/// One capsule of diameter r/d at (x, y) in units of d.
pub fn one(r: f64, x: f64, y: f64) -> String {
    format!("[[capsules.list]]\nr_over_d = {r}\ncenter = [{x}, {y}]\n")
}

/// Run `res` on `kind` in `precision`, sampling the invariants `samples` times.
pub fn run(res: &Resolved, kind: BackendKind, precision: Precision, samples: u64) -> Outcome {
    let (mut b, _) = create(kind, precision, &res.domain, 1).unwrap();
    let setup = res.capsules.as_ref().expect("capsules");
    let mut sys = setup.system();
    let axis = res.expansion.map_or(0.0, |e| e.axis_y);
    let d = res.units.l_ref;
    let dom = &res.domain;
    let solids: Vec<[f64; 2]> = (0..dom.nx * dom.ny)
        .filter(|n| dom.solid[*n])
        .map(|n| [(n % dom.nx) as f64, (n / dom.nx) as f64])
        .collect();
    let mut o = Outcome {
        failure: None,
        t_star: 0.0,
        area_drift: 0.0,
        area_series: Vec::new(),
        max_stretch: 0.0,
        crossed: false,
        off_axis: 0.0,
        wall_gap: f64::INFINITY,
        rho_dev: 0.0,
        x_cm: Vec::new(),
    };
    let every = (res.steps / samples).max(1);
    let mut done = 0;
    let observe = |sys: &capflow::membrane::CapsuleSystem, o: &mut Outcome, step: u64| {
        let mut worst: f64 = 0.0;
        o.x_cm.clear();
        for (c, g) in sys.capsules.iter().zip(sys.diagnostics()) {
            let a = (g.area_ratio - 1.0).abs();
            worst = worst.max(a);
            o.max_stretch = o.max_stretch.max(g.stretch.abs());
            o.off_axis = o.off_axis.max((g.centre[1] - axis).abs() / d);
            o.crossed |= self_intersection(&c.x).is_some();
            o.x_cm.push(g.centre[0] / d);
            // walls: the expansion's channel walls and the top and bottom edges
            for p in &c.x {
                o.wall_gap = o.wall_gap.min(p[1] + 0.5).min(dom.ny as f64 - 0.5 - p[1]);
                for s in &solids {
                    if (s[0] - p[0]).abs() < 3.0 && (s[1] - p[1]).abs() < 3.0 {
                        let g = (s[0] - p[0]).abs().max((s[1] - p[1]).abs()) - 0.5;
                        o.wall_gap = o.wall_gap.min(g);
                    }
                }
            }
        }
        o.area_drift = o.area_drift.max(worst);
        o.area_series.push((res.units.t_star(step), worst));
        o.t_star = res.units.t_star(step);
    };
    observe(&sys, &mut o, 0);
    while done < res.steps {
        let n = every.min(res.steps - done);
        for _ in 0..n {
            if let Err(e) = sys.step(&mut *b) {
                o.failure = Some(e.to_string());
                break;
            }
            done += 1;
        }
        observe(&sys, &mut o, done);
        if o.failure.is_some() {
            break;
        }
    }
    let f = b.fields();
    o.rho_dev = f
        .drho
        .iter()
        .zip(&dom.solid)
        .filter(|(_, s)| !**s)
        .map(|(r, _)| {
            if r.is_finite() {
                r.abs()
            } else {
                f64::INFINITY
            }
        })
        .fold(0.0, f64::max);
    o
}

/// Print an outcome on one line (kept in the test log).
pub fn report(name: &str, o: &Outcome) {
    eprintln!(
        "{name}: t*={:.2} failure={:?} area_drift={:.2e} max_stretch={:.3e} crossed={} off_axis={:.2e} wall_gap={:.2} rho_dev={:.2e} x_cm/d={:?}",
        o.t_star, o.failure, o.area_drift, o.max_stretch, o.crossed, o.off_axis, o.wall_gap, o.rho_dev, o.x_cm
    );
}

/// Run `capflow run` on scene text (no frames, no VTK) and return (exit code, stderr).
pub fn cli_run(text: &str, l: usize, until: f64, name: &str) -> (i32, String) {
    let dir = std::env::temp_dir().join(format!("capflow-hard-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scene = dir.join("scene.toml");
    std::fs::write(
        &scene,
        format!("{text}\n[output]\nquantities = []\nvtk = false\n"),
    )
    .unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_capflow"))
        .current_dir(&dir)
        .args([
            "run",
            scene.to_str().unwrap(),
            "--quiet",
            "--backend",
            "cpu",
            "--threads",
            "1",
        ])
        .args(["--l", &l.to_string(), "--until", &until.to_string()])
        .arg("--out")
        .arg(dir.join("out"))
        .output()
        .unwrap();
    std::fs::remove_dir_all(&dir).ok();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}
