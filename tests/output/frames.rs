//! PNG frames and plots: sizes, colours at known pixels (expected colours computed
//! from `colorous` directly, not through the code under test), solids, NaNs,
//! outlines, y up; and sample frames and plots of a channel-to-reservoir-like field,
//! written to `$CAPFLOW_SAMPLE_DIR` (default: a folder under the system temp dir) so a
//! person can look at them.

use std::path::PathBuf;

use capflow::domain::Fields;
use capflow::lattice::CS2;
use capflow::output::{
    render_frame, write_frame_png, write_plot, ColorMap, Frame, FrameStyle, Plot, Quantity, Range,
    Scales,
};

fn sample_dir() -> PathBuf {
    std::env::var_os("CAPFLOW_SAMPLE_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("output-frames"))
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
    // the paper's l = 500 only when someone asks for samples (it is slower)
    let big = std::env::var_os("CAPFLOW_SAMPLE_DIR").is_some();
    let cases: &[(usize, usize, &str)] = if big {
        &[(100, 20, "auto"), (200, 40, "one"), (500, 100, "one")]
    } else {
        &[(100, 20, "auto"), (200, 40, "one")]
    };
    for &(l, d, style_name) in cases {
        let started = std::time::Instant::now();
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
        eprintln!(
            "l = {l}: 4 frames in {:.2} s",
            started.elapsed().as_secs_f64()
        );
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
    write_plot(&path, &plot).unwrap();
    let plot = Plot::new("perimeter stretch", "t*", "(P-P0)/P0").with(
        "capsule 1",
        t.iter().map(|t| [*t, 2e-3 * (t / 3.0).sin()]).collect(),
    );
    write_plot(&dir.join("plot_stretch.png"), &plot).unwrap();
    eprintln!("samples in {}", dir.display());
}

fn decode(path: &std::path::Path) -> (u32, u32, Vec<u8>) {
    let dec = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    assert_eq!(info.bit_depth, png::BitDepth::Eight);
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

fn px(img: &(u32, u32, Vec<u8>), x: u32, y: u32) -> [u8; 3] {
    let i = 3 * (y * img.0 + x) as usize;
    [img.2[i], img.2[i + 1], img.2[i + 2]]
}

const NX: usize = 8;
const NY: usize = 4;

/// v(x, y) = x / 7 on [0, 1], one solid node, one NaN.
fn field() -> (Vec<f64>, Vec<bool>) {
    let mut v = vec![0.0; NX * NY];
    let mut solid = vec![false; NX * NY];
    for y in 0..NY {
        for x in 0..NX {
            v[y * NX + x] = x as f64 / 7.0 + 0.01 * y as f64;
        }
    }
    solid[2 * NX + 5] = true; // (5, 2)
    v[3 * NX + 7] = f64::NAN; // (7, 3)
    (v, solid)
}

#[test]
fn bare_frame_maps_values_to_the_colour_map_with_y_up() {
    let dir = sample_dir();
    let (v, solid) = field();
    let outline = vec![vec![[1.0, 0.5], [1.0, 2.5], [3.0, 2.5], [3.0, 0.5]]];
    let s = 3u32;
    for cmap in [ColorMap::Viridis, ColorMap::Diverging] {
        let frame = Frame {
            nx: NX,
            ny: NY,
            values: &v,
            solid: Some(&solid),
            range: Range::new(0.0, 1.0),
            colormap: cmap,
            title: "",
            caption: "",
            outlines: &outline,
        };
        let style = FrameStyle {
            upscale: s,
            decorations: false,
            ..FrameStyle::default()
        };
        let path = dir.join(format!("bare_{cmap:?}.png"));
        write_frame_png(&path, &frame, &style).unwrap();
        let img = decode(&path);
        assert_eq!((img.0, img.1), (NX as u32 * s, NY as u32 * s));
        let expect = |t: f64| match cmap {
            ColorMap::Viridis => colorous::VIRIDIS.eval_continuous(t).as_array(),
            ColorMap::Diverging => colorous::RED_BLUE.eval_continuous(1.0 - t).as_array(),
        };
        // node (x, y) -> pixels x*s.., rows (NY-1-y)*s..; check the block's far corner
        for (x, y) in [(0usize, 0usize), (6, 0), (7, 1), (4, 3), (6, 3)] {
            let t = (x as f64 / 7.0 + 0.01 * y as f64).clamp(0.0, 1.0);
            let (pxx, pyy) = (x as u32 * s + s - 1, (NY - 1 - y) as u32 * s + s - 1);
            assert_eq!(px(&img, pxx, pyy), expect(t), "{cmap:?} node ({x}, {y})");
        }
        // solid grey, NaN magenta
        assert_eq!(
            px(&img, 5 * s + 1, (NY - 1 - 2) as u32 * s + 1),
            [128, 128, 128]
        );
        assert_eq!(px(&img, 7 * s + 1, 1), [255, 0, 255]);
        // the outline's left edge runs along x = 1 (pixel column 1.5 * s = 4.5 -> 4)
        // between y = 0.5 and 2.5 (rows 1.5 s .. 7.5 s): black on row for y = 1
        let row = ((NY as f64 - 0.5 - 1.0) * s as f64) as u32;
        assert_eq!(px(&img, (1.5 * s as f64) as u32, row), [0, 0, 0]);
        // just outside the line the field colour is untouched
        let t = 0.0 / 7.0 + 0.01;
        assert_eq!(px(&img, 0, row), expect(t));
    }
}

#[test]
fn decorated_frame_contains_the_field_and_a_colour_bar() {
    let (v, solid) = field();
    let frame = Frame {
        nx: NX,
        ny: NY,
        values: &v,
        solid: Some(&solid),
        range: Range::new(0.0, 1.0),
        colormap: ColorMap::Viridis,
        title: "u_x/u_max",
        caption: "t* = 1.25",
        outlines: &[],
    };
    let bare = render_frame(
        &frame,
        &FrameStyle {
            upscale: 4,
            decorations: false,
            ..FrameStyle::default()
        },
    )
    .unwrap();
    let full = render_frame(
        &frame,
        &FrameStyle {
            upscale: 4,
            ..FrameStyle::default()
        },
    )
    .unwrap();
    assert!(full.width > bare.width + 20 && full.height > bare.height);
    // the bare field appears verbatim somewhere in the decorated frame
    let found = (0..=full.height - bare.height).any(|oy| {
        (0..=full.width - bare.width).any(|ox| {
            (0..bare.height).all(|y| {
                let a = 3 * ((oy + y) * full.width + ox) as usize;
                let b = 3 * (y * bare.width) as usize;
                full.data[a..a + 3 * bare.width as usize]
                    == bare.data[b..b + 3 * bare.width as usize]
            })
        })
    });
    assert!(found, "field block not found in the decorated frame");
    // iso-lines at the colour bar's ticks (0.2, 0.4 ... on this ramp) darken pixels
    // of the field, and only darken them
    let lined = render_frame(
        &frame,
        &FrameStyle {
            upscale: 4,
            decorations: false,
            contours: true,
            ..FrameStyle::default()
        },
    )
    .unwrap();
    let luma = |p: &[u8]| p.iter().map(|c| *c as u32).sum::<u32>();
    let changed: Vec<(u32, u32)> = lined
        .data
        .chunks(3)
        .zip(bare.data.chunks(3))
        .filter(|(a, b)| a != b)
        .map(|(a, b)| (luma(a), luma(b)))
        .collect();
    assert!(changed.len() > 20, "no iso-lines drawn: {}", changed.len());
    assert!(changed.iter().all(|(a, b)| a < b), "iso-lines are dark");
    // the colour bar: some column holds both ends of the map
    let lo = colorous::VIRIDIS.eval_continuous(0.0).as_array();
    let hi = colorous::VIRIDIS.eval_continuous(1.0).as_array();
    let has = |c: [u8; 3]| (0..full.height).any(|y| (0..full.width).any(|x| full.get(x, y) == c));
    assert!(has(lo) || has(colorous::VIRIDIS.eval_continuous(0.01).as_array()));
    assert!(has(hi) || has(colorous::VIRIDIS.eval_continuous(0.99).as_array()));
    // text was drawn: black pixels in the title band
    let black = (0..8 * 4).any(|y| (0..full.width).any(|x| full.get(x, y) == [0, 0, 0]));
    assert!(black);
}

#[test]
fn frame_sizes_are_checked() {
    let v = vec![0.0; 5];
    let frame = Frame {
        nx: 3,
        ny: 3,
        values: &v,
        solid: None,
        range: Range::new(0.0, 1.0),
        colormap: ColorMap::Viridis,
        title: "",
        caption: "",
        outlines: &[],
    };
    let path = sample_dir().join("bad_frame.png");
    let err = write_frame_png(&path, &frame, &FrameStyle::default()).unwrap_err();
    assert!(err.to_string().contains("bad_frame.png"), "{err}");
    assert!(err.to_string().contains("5 values"), "{err}");
}

#[test]
fn plot_decodes_with_series_colours_and_refuses_no_data() {
    let dir = sample_dir();
    let t: Vec<f64> = (0..50).map(|k| k as f64 * 0.2).collect();
    let mut plot = Plot::new("u_cm,x/u_max", "t*", "u_cm,x/u_max")
        .with("capsule 1", t.iter().map(|t| [*t, 0.5 + 0.1 * t]).collect())
        .with(
            "capsule 2",
            t.iter()
                .map(|t| [*t, if *t > 4.0 && *t < 5.0 { f64::NAN } else { 0.4 }])
                .collect(),
        );
    plot.width = 640;
    plot.height = 400;
    let path = dir.join("plot_ucm.png");
    write_plot(&path, &plot).unwrap();
    let img = decode(&path);
    assert_eq!((img.0, img.1), (640, 400));
    for k in 0..2 {
        let c = colorous::CATEGORY10[k].as_array();
        let n = (0..img.1)
            .flat_map(|y| (0..img.0).map(move |x| (x, y)))
            .filter(|(x, y)| px(&img, *x, *y) == c)
            .count();
        assert!(n > 100, "series {k} drawn ({n} pixels)");
    }
    // the SVG beside it parses and carries the text as text
    let svg = std::fs::read_to_string(dir.join("plot_ucm.svg")).unwrap();
    let doc = roxmltree::Document::parse(&svg).unwrap();
    assert!(doc
        .descendants()
        .any(|n| n.has_tag_name("text") && n.text().map(str::trim) == Some("capsule 2")));
    let empty = Plot::new("", "t*", "y").with("nothing", vec![[f64::NAN, 1.0]]);
    assert!(write_plot(&dir.join("empty.png"), &empty).is_err());
}

#[test]
fn a_sequence_keeps_the_range_of_its_first_frame() {
    use capflow::output::FrameSequence;
    let dir = sample_dir().join("seq");
    let (mut f, solid, caps, u_max) = scene(40, 8);
    let scales = Scales::new(u_max, CS2);
    let mut seq = FrameSequence::new(Quantity::Uy, &dir, FrameStyle::auto(f.nx, f.ny), None);
    assert!(seq.range().is_none());
    let p0 = seq.write(0, &f, Some(&solid), &scales, 0.0, &caps).unwrap();
    let r = seq.range().unwrap();
    assert_eq!(r.lo, -r.hi, "u_y is drawn symmetric");
    for u in f.uy.iter_mut() {
        *u *= 3.0;
    }
    let p1 = seq.write(1, &f, Some(&solid), &scales, 0.5, &caps).unwrap();
    assert_eq!(seq.range(), Some(r));
    assert_eq!(p0.file_name().unwrap(), "uy_000000.png");
    assert_eq!(p1, dir.join("uy_000001.png"));
    assert_eq!(seq.written(), 2);
    decode(&p1);
}

#[test]
fn the_embedded_font_draws_every_character_the_figures_use() {
    use capflow::output::chart::{render_png, text_width, Anchor, Canvas};
    // ASCII and the symbols of the axis titles and log ticks
    let mut text: Vec<String> = (32u8..127)
        .map(|c| c as char)
        .collect::<Vec<_>>()
        .chunks(32)
        .map(|c| c.iter().collect())
        .collect();
    text.push("δp = (p − p₀)/p₀   ρ u_max²   2×10⁻⁷ 10⁵".into());
    let mut c = Canvas::new(1000, 40 * text.len() as u32 + 20);
    for (row, s) in text.iter().enumerate() {
        c.text([10, 30 + 40 * row as i32], s.clone(), 24.0, Anchor::Left);
    }
    let img = render_png(&c).unwrap();
    img.save_png(&sample_dir().join("font.png")).unwrap();
    for (row, s) in text.iter().enumerate() {
        let (y0, y1) = (12 + 40 * row as u32, 48 + 40 * row as u32);
        let ink = (y0..y1)
            .flat_map(|y| (0..img.width).map(move |x| (x, y)))
            .filter(|(x, y)| img.get(*x, *y)[0] < 128)
            .count();
        assert!(
            ink > 20 * s.chars().filter(|c| !c.is_whitespace()).count(),
            "row {row}: {ink} dark pixels"
        );
    }
    assert!(text_width("u_max", 24.0) > text_width("u", 24.0) + 40);
}
