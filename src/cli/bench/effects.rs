//! The effect rows of `capflow bench`: what each effect a scene can switch on costs,
//! as the step time of the same lattice with one more effect each, relative to the
//! bare fused kernel (a fully periodic box of the same size: bulk nodes only, no
//! boundary pass, no force) in the same run. Rows are measured in interleaved rounds
//! (every row once per round) so that load from other work spreads over all rows;
//! the median per row is reported.

use capflow::backend::{create, Backend, BackendKind, Precision};

use capflow::domain::{Domain, EdgeBc};
use capflow::ib::Stencils;
use capflow::membrane::CapsuleSystem;
use capflow::scene::{self, Overrides, Resolved};
use std::time::Instant;

/// Steps of the warm-up round.
const WARM_UP: u64 = 1500;

/// One row: name, median ms per step, ratio to the bare kernel.
#[derive(Debug, Clone, serde::Serialize)]
pub struct EffectRow {
    /// What the row adds.
    pub name: String,
    /// Median wall time per step, ms.
    pub ms: f64,
    /// Ratio to the bare fused kernel.
    pub ratio: f64,
    /// Fluid node updates per microsecond (the bare kernel's box has more fluid nodes
    /// than the scene: this column compares cost per node).
    pub mlups: f64,
}

/// The effect rows of one backend.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Effects {
    /// Backend, in words.
    pub backend: String,
    /// Lattice.
    pub nx: usize,
    /// Lattice.
    pub ny: usize,
    /// Rounds (each row measured once per round).
    pub rounds: usize,
    /// Steps per measurement.
    pub steps: u64,
    /// The rows, bare kernel first.
    pub rows: Vec<EffectRow>,
}

impl std::fmt::Display for Effects {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "effects ({}, {} x {}, median of {} rounds of {} steps):",
            self.backend, self.nx, self.ny, self.rounds, self.steps
        )?;
        writeln!(
            f,
            "{:<44} {:>10} {:>8} {:>8}",
            "", "ms/step", "ratio", "MLUPs"
        )?;
        for r in &self.rows {
            writeln!(
                f,
                "{:<44} {:>10.3} {:>7.3}x {:>8.1}",
                r.name, r.ms, r.ratio, r.mlups
            )?;
        }
        Ok(())
    }
}

/// A configuration: a backend and, optionally, capsules stepped with it.
struct Config {
    name: &'static str,
    backend: Box<dyn Backend>,
    sys: Option<CapsuleSystem>,
}

fn capsules(res: &Resolved, count: usize, probes: bool, e_b: f64) -> anyhow::Result<CapsuleSystem> {
    let mut sc = res.scene.clone();
    let mut c = super::capsules::paper(count);
    c.hydrodynamic_probes = probes;
    c.e_b = e_b;
    sc.capsules = Some(c);
    let r = scene::resolve(sc, &res.source, &Overrides::default())?;
    Ok(r.capsules
        .ok_or_else(|| anyhow::anyhow!("no capsules resolved"))?
        .system())
}

/// Measure the effect rows on the scene's lattice (an expansion scene: the capsules
/// start in its channel).
pub fn effects(res: &Resolved, gpu: bool, threads: usize, steps: u64) -> anyhow::Result<Effects> {
    let kind = if gpu {
        BackendKind::Gpu
    } else {
        BackendKind::Cpu
    };
    let d = &res.domain;
    let mk = |dom: &Domain| -> anyhow::Result<Box<dyn Backend>> {
        Ok(create(kind, Precision::F32, dom, threads)?.0)
    };
    let bare = Domain::new_box(d.nx, d.ny, [EdgeBc::Periodic; 4], d.tau);
    let mut fluid = d.clone();
    fluid.body_force = [0.0; 2];
    let mut body = fluid.clone();
    body.body_force = [1e-9, 0.0];
    let mut configs = [
        Config {
            name: "bare fused kernel (periodic box)",
            backend: mk(&bare)?,
            sys: None,
        },
        Config {
            name: "fluid-only scene",
            backend: mk(&fluid)?,
            sys: None,
        },
        Config {
            name: "+ body force",
            backend: mk(&body)?,
            sys: None,
        },
        Config {
            name: "+ one capsule, no probes, no bending",
            backend: mk(&fluid)?,
            sys: Some(capsules(res, 1, false, 0.0)?),
        },
        Config {
            name: "+ probes",
            backend: mk(&fluid)?,
            sys: Some(capsules(res, 1, true, 0.0)?),
        },
        Config {
            name: "+ bending",
            backend: mk(&fluid)?,
            sys: Some(capsules(res, 1, true, 0.05)?),
        },
        Config {
            name: "three capsules with repulsion",
            backend: mk(&fluid)?,
            sys: Some(capsules(res, 3, true, 0.05)?),
        },
    ];
    // a one-point interpolation waits for the GPU's submitted steps
    let probe = Stencils {
        start: vec![0, 1],
        node: vec![(d.ny / 2 * d.nx + d.nx / 2) as u32],
        weight: vec![1.0],
    };
    let info = configs[0].backend.info();
    let rounds = 5;
    let mut times = vec![Vec::new(); configs.len()];
    for round in 0..=rounds {
        for (k, c) in configs.iter_mut().enumerate() {
            // round 0 warms up (pages, pipelines, caches) and runs past the start-up
            // transient, whose f32 populations pass through subnormal values far from
            // the inlet until the first disturbance has crossed the lattice (600 x 200:
            // 21 000 after 400 steps, none after 800, those steps 2.4x slower; 1500 x
            // 500: none left after 2100-2200 steps, the kernel bench's warm-up)
            let n = if round == 0 {
                steps.max(WARM_UP).max(2 * (d.nx + d.ny) as u64)
            } else {
                steps
            };
            let t = Instant::now();
            match &mut c.sys {
                None => c.backend.step(n),
                Some(s) => {
                    for _ in 0..n {
                        s.step(&mut *c.backend)?;
                    }
                }
            }
            c.backend.interpolate(&probe);
            if round > 0 {
                times[k].push(t.elapsed().as_secs_f64() * 1e3 / steps as f64);
            }
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let ms: Vec<f64> = times.iter_mut().map(median).collect();
    Ok(Effects {
        backend: format!("{} {}", info.kind, info.device),
        nx: d.nx,
        ny: d.ny,
        rounds,
        steps,
        rows: configs
            .iter()
            .zip(&ms)
            .map(|(c, m)| EffectRow {
                name: c.name.into(),
                ms: *m,
                ratio: m / ms[0],
                mlups: c.backend.domain().fluid_nodes() as f64 / (m * 1e3),
            })
            .collect(),
    })
}
