//! Sample frames and plots of a channel-to-reservoir-like field, written to
//! `$CAPFLOW_SAMPLE_DIR` (default: a folder under the system temp dir) so a person can
//! look at them; the test checks they decode.

use std::path::PathBuf;

use capflow::domain::Fields;
use capflow::lattice::CS2;
use capflow::output::{write_frame_png, write_plot_png, Frame, FrameStyle, Plot, Quantity, Scales};

fn sample_dir() -> PathBuf {
    std::env::var_os("CAPFLOW_SAMPLE_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            std::env::temp_dir().join(format!("capflow-samples-{}", std::process::id()))
        })
}

/// A narrow channel of height d opening at x = lc into the full height l.
fn scene(l: usize, d: usize) -> (Fields, Vec<bool>, Vec<Vec<[f64; 2]>>, f64) {
    let (nx, ny) = (3 * l, l);
    let lc = 5 * d;
    let u_max = 1e-4;
    let lo = (l - d) / 2;
    let mut f = Fields::zeros(nx, ny);
    let mut solid = vec![false; nx * ny];
    for y in 0..ny {
        for x in 0..nx {
            let i = y * nx + x;
            let yc = y as f64 - (ny as f64 - 1.0) / 2.0;
            if x < lc && (y < lo || y >= lo + d) {
                solid[i] = true;
                continue;
            }
            // a jet that spreads past the step
            let spread = d as f64 / 2.0 + 0.25 * (x as f64 - lc as f64).max(0.0);
            let a = (d as f64 / 2.0) / spread;
            let s = (1.0 - (yc / spread).powi(2)).max(0.0);
            f.ux[i] = u_max * a * s;
            f.uy[i] = u_max * a * 0.5 * yc / spread * s * if x >= lc { 1.0 } else { 0.0 };
            f.drho[i] = (nx as f64 - x as f64) * 2e-7 - 3e-5;
        }
    }
    let r = 0.25 * d as f64;
    let caps = (1..=3)
        .map(|k| {
            let cx = k as f64 * d as f64 * 1.0 + 2.0 * d as f64;
            (0..64)
                .map(|j| {
                    let th = j as f64 / 64.0 * std::f64::consts::TAU;
                    [
                        cx + 1.2 * r * th.cos(),
                        (ny as f64 - 1.0) / 2.0 + 0.8 * r * th.sin(),
                    ]
                })
                .collect()
        })
        .collect();
    (f, solid, caps, u_max)
}

#[test]
fn sample_frames_and_plot_decode() {
    let dir = sample_dir();
    for (l, d, style_name) in [(100usize, 20usize, "auto"), (200, 40, "one")] {
        let (f, solid, caps, u_max) = scene(l, d);
        let scales = Scales::new(u_max, CS2);
        for q in Quantity::ALL {
            let v = q.compute(&f, &scales);
            let range = q.fit_range(&v, Some(&solid));
            let frame = Frame {
                nx: f.nx,
                ny: f.ny,
                values: &v,
                solid: Some(&solid),
                range,
                colormap: q.colormap(),
                title: q.title(),
                caption: "t* = 5.00",
                outlines: &caps,
            };
            let style = if style_name == "auto" {
                FrameStyle::auto(f.nx, f.ny)
            } else {
                FrameStyle::default()
            };
            let path = dir.join(format!("frame_{}_{}_l{}.png", q.name(), style_name, l));
            write_frame_png(&path, &frame, &style).unwrap();
            let dec = png::Decoder::new(std::fs::File::open(&path).unwrap());
            let reader = dec.read_info().unwrap();
            assert!(reader.info().width as usize >= f.nx * style.upscale as usize);
        }
    }
    let t: Vec<f64> = (0..=200).map(|k| k as f64 * 0.1).collect();
    let plot = Plot::new("capsule centre", "t*", "x_cm/d")
        .with("capsule 1", t.iter().map(|t| [*t, 1.0 + 0.8 * t]).collect())
        .with(
            "capsule 2",
            t.iter()
                .map(|t| [*t, 2.0 + 0.7 * t - 0.01 * t * t])
                .collect(),
        )
        .with(
            "capsule 3",
            t.iter()
                .map(|t| [*t, 3.0 + 0.5 * t * (1.0 - (-t).exp())])
                .collect(),
        );
    let path = dir.join("plot_xcm.png");
    write_plot_png(&path, &plot).unwrap();
    let plot = Plot::new("perimeter stretch", "t*", "(P-P0)/P0").with(
        "capsule 1",
        t.iter().map(|t| [*t, 2e-3 * (t / 3.0).sin()]).collect(),
    );
    write_plot_png(&dir.join("plot_stretch.png"), &plot).unwrap();
    eprintln!("samples in {}", dir.display());
}
