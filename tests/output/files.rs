//! Atomic writes, VTK (.vti/.vtp/.pvd) read back with a small reader of our own,
//! CSV series and the summary JSON.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use capflow::domain::Fields;
use capflow::lattice::CS2;
use capflow::output::{
    csv::partial_path, write_bytes_atomic, write_summary, write_vti, write_vtp, CsvWriter,
    OutputError, PvdWriter, VtkEncoding,
};

/// A fresh empty folder for one test.
fn scratch(name: &str) -> PathBuf {
    let root = std::env::var_os("CAPFLOW_SAMPLE_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("output-files"));
    let d = root.join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

// ---------------------------------------------------------------- atomic

#[test]
fn atomic_write_leaves_only_the_final_file() {
    let d = scratch("atomic");
    let p = d.join("a.txt");
    write_bytes_atomic(&p, b"first").unwrap();
    write_bytes_atomic(&p, b"second").unwrap();
    assert_eq!(std::fs::read(&p).unwrap(), b"second");
    assert_eq!(names(&d), vec!["a.txt"]);
    // missing folders are created
    let q = d.join("sub/dir/b.txt");
    write_bytes_atomic(&q, b"x").unwrap();
    assert_eq!(std::fs::read(&q).unwrap(), b"x");
}

#[test]
fn atomic_write_fails_cleanly_and_keeps_the_old_file() {
    let d = scratch("atomic-fail");
    let file = d.join("plain.txt");
    std::fs::write(&file, b"I am a file").unwrap();
    // a folder under a regular file cannot exist
    let bad = file.join("frames").join("f.png");
    let err = write_bytes_atomic(&bad, b"data").unwrap_err();
    assert!(matches!(err, OutputError::Io { .. }), "{err:?}");
    let msg = err.to_string();
    assert!(msg.contains("plain.txt"), "message names the path: {msg}");
    // a failing writer removes its temporary and leaves the old content
    let p = d.join("keep.txt");
    std::fs::write(&p, b"old").unwrap();
    let err = capflow::output::write_atomic(&p, |_w| Err(OutputError::invalid(&p, "boom")));
    assert!(err.is_err());
    assert_eq!(std::fs::read(&p).unwrap(), b"old");
    assert_eq!(names(&d), vec!["keep.txt", "plain.txt"]);
}

// ---------------------------------------------------------------- a tiny XML reader

#[derive(Debug, Clone)]
struct Element {
    name: String,
    attrs: HashMap<String, String>,
    text: String,
    children: Vec<Element>,
}

impl Element {
    fn find_all<'a>(&'a self, name: &str, out: &mut Vec<&'a Element>) {
        if self.name == name {
            out.push(self);
        }
        for c in &self.children {
            c.find_all(name, out);
        }
    }
    fn all(&self, name: &str) -> Vec<&Element> {
        let mut v = Vec::new();
        self.find_all(name, &mut v);
        v
    }
}

/// Parse well-formed XML (elements, quoted attributes, text, a leading `<?xml ?>`);
/// panics on anything malformed: unbalanced tags, unquoted attributes, stray `<`.
fn parse_xml(s: &str) -> Element {
    let s = s.trim_start();
    let s = if s.starts_with("<?xml") {
        &s[s.find("?>").expect("unterminated declaration") + 2..]
    } else {
        s
    };
    let mut stack: Vec<Element> = vec![Element {
        name: "#doc".into(),
        attrs: HashMap::new(),
        text: String::new(),
        children: vec![],
    }];
    let mut rest = s;
    while !rest.is_empty() {
        if let Some(r) = rest.strip_prefix("</") {
            let end = r.find('>').expect("unterminated end tag");
            let name = r[..end].trim();
            let el = stack.pop().unwrap();
            assert_eq!(el.name, name, "mismatched end tag");
            stack.last_mut().unwrap().children.push(el);
            rest = &r[end + 1..];
        } else if let Some(r) = rest.strip_prefix('<') {
            let end = r.find('>').expect("unterminated tag");
            let mut body = &r[..end];
            let selfclose = body.ends_with('/');
            if selfclose {
                body = &body[..body.len() - 1];
            }
            assert!(!body.contains('<'), "stray < in tag");
            let name_end = body.find(char::is_whitespace).unwrap_or(body.len());
            let name = body[..name_end].to_string();
            let mut attrs = HashMap::new();
            let mut a = body[name_end..].trim();
            while !a.is_empty() {
                let eq = a.find('=').expect("attribute without =");
                let key = a[..eq].trim().to_string();
                let v = a[eq + 1..].trim_start();
                assert!(v.starts_with('"'), "unquoted attribute {key}");
                let close = v[1..].find('"').expect("unterminated attribute") + 1;
                attrs.insert(key, v[1..close].to_string());
                a = v[close + 1..].trim_start();
            }
            let el = Element {
                name,
                attrs,
                text: String::new(),
                children: vec![],
            };
            if selfclose {
                stack.last_mut().unwrap().children.push(el);
            } else {
                stack.push(el);
            }
            rest = &r[end + 1..];
        } else {
            let end = rest.find('<').unwrap_or(rest.len());
            assert!(!rest[..end].contains('>'), "stray > in text");
            stack.last_mut().unwrap().text.push_str(&rest[..end]);
            rest = &rest[end..];
        }
    }
    assert_eq!(
        stack.len(),
        1,
        "unclosed element {}",
        stack.last().unwrap().name
    );
    let mut doc = stack.pop().unwrap();
    assert_eq!(doc.children.len(), 1, "one root element");
    doc.children.pop().unwrap()
}

fn b64_decode(s: &str) -> Vec<u8> {
    let val = |c: u8| -> u32 {
        match c {
            b'A'..=b'Z' => (c - b'A') as u32,
            b'a'..=b'z' => (c - b'a') as u32 + 26,
            b'0'..=b'9' => (c - b'0') as u32 + 52,
            b'+' => 62,
            b'/' => 63,
            _ => panic!("bad base64 char {c}"),
        }
    };
    let b = s.as_bytes();
    assert_eq!(b.len() % 4, 0);
    let mut out = Vec::new();
    for q in b.chunks(4) {
        let pad = q.iter().filter(|c| **c == b'=').count();
        let mut n = 0u32;
        for (k, c) in q.iter().enumerate() {
            n |= if *c == b'=' { 0 } else { val(*c) } << (18 - 6 * k);
        }
        let bytes = [(n >> 16) as u8, (n >> 8) as u8, n as u8];
        out.extend_from_slice(&bytes[..3 - pad]);
    }
    out
}

/// The values of every DataArray of a VTK XML file, as f64, by name (the last one of
/// a name wins; the names in our files are unique per section that matters).
fn read_arrays(text: &str) -> (Element, HashMap<String, (usize, Vec<f64>)>) {
    let root = parse_xml(text);
    assert_eq!(root.name, "VTKFile");
    let appended = root.all("AppendedData").first().map(|a| {
        assert_eq!(a.attrs["encoding"], "base64");
        let t = a.text.trim();
        t.strip_prefix('_')
            .expect("appended data starts with _")
            .to_string()
    });
    let mut out = HashMap::new();
    for da in root.all("DataArray") {
        let name = da.attrs["Name"].clone();
        let comps: usize = da
            .attrs
            .get("NumberOfComponents")
            .map(|c| c.parse().unwrap())
            .unwrap_or(1);
        let ty = da.attrs["type"].as_str();
        let vals: Vec<f64> = match da.attrs["format"].as_str() {
            "ascii" => da
                .text
                .split_whitespace()
                .map(|w| w.parse::<f64>().unwrap())
                .collect(),
            "appended" => {
                let app = appended.as_ref().expect("appended section");
                let off: usize = da.attrs["offset"].parse().unwrap();
                // this array's stream: from its offset to the next '=' run end or the
                // next array's offset; decode a generous prefix by quads
                let stream = &app[off..];
                let header = b64_decode(&stream[..12]);
                let nbytes = u64::from_le_bytes(header[..8].try_into().unwrap()) as usize;
                let chars = (8 + nbytes).div_ceil(3) * 4;
                let raw = b64_decode(&stream[..chars]);
                let data = &raw[8..8 + nbytes];
                let size = match ty {
                    "Float64" | "Int64" => 8,
                    "Int32" => 4,
                    "UInt8" => 1,
                    t => panic!("type {t}"),
                };
                assert_eq!(nbytes % size, 0);
                data.chunks(size)
                    .map(|c| match ty {
                        "Float64" => f64::from_le_bytes(c.try_into().unwrap()),
                        "Int64" => i64::from_le_bytes(c.try_into().unwrap()) as f64,
                        "Int32" => i32::from_le_bytes(c.try_into().unwrap()) as f64,
                        _ => c[0] as f64,
                    })
                    .collect()
            }
            f => panic!("format {f}"),
        };
        out.insert(name, (comps, vals));
    }
    (root, out)
}

#[allow(clippy::needless_range_loop)]
fn test_fields(nx: usize, ny: usize) -> (Fields, Vec<bool>) {
    let mut f = Fields::zeros(nx, ny);
    let mut solid = vec![false; nx * ny];
    for i in 0..nx * ny {
        // non-trivial values with many digits
        let s = (i as f64 * 0.731).sin();
        f.drho[i] = 1e-5 * s + 1.234_567_890_123e-7;
        f.ux[i] = 1.7e-4 * (i as f64 * 0.37).cos();
        f.uy[i] = -3.3e-5 * s;
        solid[i] = i % 7 == 3;
    }
    (f, solid)
}

#[test]
fn vti_round_trips_in_both_encodings() {
    let d = scratch("vti");
    let (nx, ny) = (5, 3);
    let (f, solid) = test_fields(nx, ny);
    let p0 = CS2 * 0.999;
    for enc in [VtkEncoding::Ascii, VtkEncoding::Binary] {
        let path = d.join(format!("f_{enc:?}.vti"));
        write_vti(&path, &f, Some(&solid), p0, Some(2.5), enc).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let (root, arrays) = read_arrays(&text);
        assert_eq!(root.attrs["type"], "ImageData");
        let img = &root.all("ImageData")[0];
        assert_eq!(img.attrs["WholeExtent"], "0 4 0 2 0 0");
        assert_eq!(arrays["TimeValue"].1, vec![2.5]);
        let (c, rho) = &arrays["rho"];
        assert_eq!(*c, 1);
        assert_eq!(rho.len(), nx * ny);
        let (c, vel) = &arrays["velocity"];
        assert_eq!(*c, 3);
        let (_, p) = &arrays["pressure"];
        let (_, s) = &arrays["solid"];
        for i in 0..nx * ny {
            assert_eq!(rho[i], 1.0 + f.drho[i], "{enc:?} rho[{i}]");
            assert_eq!(vel[3 * i], f.ux[i]);
            assert_eq!(vel[3 * i + 1], f.uy[i]);
            assert_eq!(vel[3 * i + 2], 0.0);
            assert_eq!(p[i], CS2 * (1.0 + f.drho[i]) - p0);
            assert_eq!(s[i], solid[i] as u8 as f64);
        }
    }
    assert_eq!(names(&d), vec!["f_Ascii.vti", "f_Binary.vti"]);
}

#[test]
fn vti_refuses_mismatched_sizes() {
    let d = scratch("vti-bad");
    let (mut f, _) = test_fields(4, 4);
    f.ux.pop();
    let err = write_vti(&d.join("x.vti"), &f, None, CS2, None, VtkEncoding::Binary).unwrap_err();
    assert!(err.to_string().contains("x.vti"));
    assert!(names(&d).is_empty());
}

#[test]
fn vtp_holds_closed_polygons_with_ids() {
    let d = scratch("vtp");
    let caps: Vec<Vec<[f64; 2]>> = (0..3)
        .map(|k| {
            (0..(5 + k))
                .map(|j| {
                    let th = j as f64 / (5 + k) as f64 * std::f64::consts::TAU;
                    [10.0 * k as f64 + th.cos(), 4.0 + th.sin()]
                })
                .collect()
        })
        .collect();
    for enc in [VtkEncoding::Ascii, VtkEncoding::Binary] {
        let path = d.join(format!("c_{enc:?}.vtp"));
        write_vtp(&path, &caps, Some(1.0), enc).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let (root, arrays) = read_arrays(&text);
        let piece = &root.all("Piece")[0];
        assert_eq!(piece.attrs["NumberOfPoints"], "18");
        assert_eq!(piece.attrs["NumberOfPolys"], "3");
        let (_, pts) = &arrays["Points"];
        assert_eq!(pts.len(), 3 * 18);
        assert_eq!(pts[3 * 5], caps[1][0][0]);
        assert_eq!(arrays["offsets"].1, vec![5.0, 11.0, 18.0]);
        assert_eq!(
            arrays["connectivity"].1,
            (0..18).map(|i| i as f64).collect::<Vec<_>>()
        );
        // the cell capsule_id comes after the point one in document order, so it is
        // the one kept by name: ids 0, 1, 2
        let cell = root.all("CellData")[0].all("DataArray")[0].clone();
        assert_eq!(cell.attrs["Name"], "capsule_id");
        assert_eq!(arrays["capsule_id"].1, vec![0.0, 1.0, 2.0]);
        let point = root.all("PointData")[0].all("DataArray")[0].clone();
        assert_eq!(point.attrs["Name"], "capsule_id");
    }
    let err = write_vtp(
        &d.join("bad.vtp"),
        &[vec![[0.0, 0.0]; 2]],
        None,
        VtkEncoding::Ascii,
    )
    .unwrap_err();
    assert!(err.to_string().contains("capsule 1 has 2 vertices"));
}

#[test]
fn pvd_lists_the_series_and_resumes() {
    let d = scratch("pvd");
    let mut pvd = PvdWriter::new(d.join("fields.pvd"));
    pvd.add(0.0, &d.join("vti/f_000000.vti")).unwrap();
    pvd.add(0.5, &d.join("vti/f_000001.vti")).unwrap();
    pvd.add_part(0.5, 1, &d.join("vtp/c_000001.vtp")).unwrap();
    let root = parse_xml(&std::fs::read_to_string(d.join("fields.pvd")).unwrap());
    assert_eq!(root.attrs["type"], "Collection");
    let ds = root.all("DataSet");
    assert_eq!(ds.len(), 3);
    assert_eq!(ds[1].attrs["file"], "vti/f_000001.vti");
    assert_eq!(ds[1].attrs["timestep"].parse::<f64>().unwrap(), 0.5);
    assert_eq!(ds[2].attrs["part"], "1");
    let again = PvdWriter::resume(d.join("fields.pvd"), 0.25).unwrap();
    assert_eq!(again.len(), 1);
    assert_eq!(names(&d), vec!["fields.pvd"]);
}

// ---------------------------------------------------------------- csv

#[test]
fn csv_rows_are_on_disk_before_finish_and_renamed_after() {
    let d = scratch("csv");
    let path = d.join("series.csv");
    let mut w = CsvWriter::create(&path, &["t*", "x_cm/d", "note,with comma"]).unwrap();
    w.row(&[0.0, 1.0, 1.5e-7]).unwrap();
    w.row(&[0.5, 1.25, f64::NAN]).unwrap();
    // a killed run would leave exactly this:
    let partial = std::fs::read_to_string(partial_path(&path)).unwrap();
    assert_eq!(
        partial,
        "t*,x_cm/d,\"note,with comma\"\n0,1,1.5e-7\n0.5,1.25,nan\n"
    );
    assert!(!path.exists());
    let err = w.row(&[1.0]).unwrap_err();
    assert!(err.to_string().contains("series.csv.partial"), "{err}");
    assert_eq!(w.rows(), 2);
    // a restart from a checkpoint at t* = 0.25 keeps the first row
    drop(w);
    let mut w = CsvWriter::resume(&path, &["t*", "x_cm/d", "note,with comma"], 0.25).unwrap();
    assert_eq!(w.rows(), 1);
    w.row(&[0.5, 1.5, 2.0]).unwrap();
    let done = w.finish().unwrap();
    assert_eq!(done, path);
    let text = std::fs::read_to_string(&path).unwrap();
    assert_eq!(
        text,
        "t*,x_cm/d,\"note,with comma\"\n0,1,1.5e-7\n0.5,1.5,2\n"
    );
    assert_eq!(names(&d), vec!["series.csv"]);
    // a header that does not match is refused
    assert!(CsvWriter::resume(&path, &["t"], 1.0).is_err());
    // round trip of full precision
    let v = 1.0f64 / 3.0;
    assert_eq!(
        capflow::output::csv::format_number(v)
            .parse::<f64>()
            .unwrap(),
        v
    );
}

// ---------------------------------------------------------------- summary

#[test]
fn summary_is_pretty_json() {
    #[derive(serde::Serialize)]
    struct S {
        re: f64,
        mlups: f64,
        name: String,
        sizes: Vec<usize>,
    }
    let d = scratch("summary");
    let path = d.join("summary.json");
    let s = S {
        re: 0.1,
        mlups: 123.5,
        name: "paper".into(),
        sizes: vec![300, 100],
    };
    write_summary(&path, &s).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains("\n  \"re\": 0.1,\n"), "{text}");
    assert!(text.ends_with("}\n"));
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["sizes"][1], 100);
    assert_eq!(names(&d), vec!["summary.json"]);
    let err = write_summary(&d.join("plain").join("x.json"), &s);
    assert!(err.is_ok(), "folders are created");
}
