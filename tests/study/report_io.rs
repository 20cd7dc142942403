//! The readers the study report uses, against their writers: `.vti` (both encodings,
//! extra arrays), `.vtp` polygons, `.pvd` entries, CSV series (finished and
//! `.partial`), and the APNG writer's frame count.

use std::path::PathBuf;

use capflow::domain::Fields;
use capflow::lattice::CS2;
use capflow::output::apng::{decode_apng, write_apng};
use capflow::output::{
    read_csv, read_pvd, read_vti, read_vtp_polygons, write_vti, write_vti_with, write_vtp,
    CsvWriter, Image, PvdWriter, VtkEncoding,
};

fn scratch(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join("study-report-io")
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn sample_fields(nx: usize, ny: usize) -> (Fields, Vec<bool>) {
    let mut f = Fields::zeros(nx, ny);
    let mut solid = vec![false; nx * ny];
    for (i, s) in solid.iter_mut().enumerate() {
        let (x, y) = ((i % nx) as f64, (i / nx) as f64);
        f.drho[i] = 1e-3 * (0.3 * x).sin() - 2.5e-4 * y;
        f.ux[i] = 0.01 * (y + 0.5).ln() + 1e-17 * x;
        f.uy[i] = -3.3e-3 * (0.7 * x * y).cos();
        *s = ((x + y) as usize).is_multiple_of(7);
    }
    (f, solid)
}

#[test]
fn vti_round_trips_exactly_in_both_encodings() {
    let d = scratch("vti");
    let (f, solid) = sample_fields(13, 7);
    let p0 = CS2 * (1.0 + 1e-4);
    for enc in [VtkEncoding::Ascii, VtkEncoding::Binary] {
        let path = d.join(format!("f_{enc:?}.vti"));
        write_vti(&path, &f, Some(&solid), p0, Some(2.5), enc).unwrap();
        let img = read_vti(&path).unwrap();
        assert_eq!((img.nx, img.ny, img.time), (13, 7, Some(2.5)));
        let back = img.fields(&path).unwrap();
        // rho = 1 + drho and back loses at most one rounding of 1 + drho
        for i in 0..13 * 7 {
            assert!(
                (back.drho[i] - f.drho[i]).abs() < 1e-15,
                "{enc:?} drho at {i}"
            );
        }
        assert_eq!(back.ux, f.ux, "{enc:?}");
        assert_eq!(back.uy, f.uy, "{enc:?}");
        assert_eq!(img.solid(), solid, "{enc:?}");
        let p = img.pressure(&path).unwrap();
        let want = CS2 * (1.0 + f.drho[5]) - p0;
        assert!((p[5] - want).abs() < 1e-17, "{enc:?} pressure");
    }
}

#[test]
fn vti_extra_arrays_read_back() {
    let d = scratch("vti-extra");
    let (f, solid) = sample_fields(6, 5);
    let rel: Vec<f64> = (0..3 * 30).map(|k| k as f64 * 0.125 - 3.0).collect();
    let path = d.join("r.vti");
    write_vti_with(
        &path,
        &f,
        Some(&solid),
        CS2,
        Some(1.0),
        VtkEncoding::Binary,
        &[("relative_velocity", 3, &rel)],
    )
    .unwrap();
    let img = read_vti(&path).unwrap();
    let a = img.array("relative_velocity").unwrap();
    assert_eq!((a.components, &a.values), (3, &rel));
    assert_eq!(img.fields(&path).unwrap().ux, f.ux);
    // a wrongly sized extra array is refused
    assert!(write_vti_with(
        &path,
        &f,
        None,
        CS2,
        None,
        VtkEncoding::Binary,
        &[("x", 3, &rel[..10])]
    )
    .is_err());
}

#[test]
fn vtp_and_pvd_round_trip() {
    let d = scratch("vtp");
    let caps = vec![
        vec![[1.5, 2.0], [2.5, 2.25], [2.0, 3.125]],
        vec![[10.0, 1.0], [11.0, 1.0], [11.0, 2.0], [10.0, 2.0]],
    ];
    for enc in [VtkEncoding::Ascii, VtkEncoding::Binary] {
        let path = d.join(format!("c_{enc:?}.vtp"));
        write_vtp(&path, &caps, Some(3.0), enc).unwrap();
        assert_eq!(read_vtp_polygons(&path).unwrap(), caps, "{enc:?}");
    }
    let mut pvd = PvdWriter::new(d.join("fields.pvd"));
    pvd.add(0.0, &d.join("fields/field_0000.vti")).unwrap();
    pvd.add(0.25, &d.join("fields/field_0001.vti")).unwrap();
    let e = read_pvd(&d.join("fields.pvd")).unwrap();
    assert_eq!(
        e,
        vec![
            (0.0, d.join("fields/field_0000.vti")),
            (0.25, d.join("fields/field_0001.vti"))
        ]
    );
}

#[test]
fn csv_reads_finished_and_partial_series() {
    let d = scratch("csv");
    let path = d.join("capsules.csv");
    let mut w = CsvWriter::create(&path, &["t_star", "capsule", "x"]).unwrap();
    w.row(&[0.0, 1.0, 0.1]).unwrap();
    w.row(&[0.5, 1.0, f64::NAN]).unwrap();
    w.row(&[1.0, 1.0, 1e-7]).unwrap();
    let t = read_csv(&path).unwrap();
    assert!(!t.complete, "read from the .partial while it grows");
    assert_eq!(t.rows.len(), 3);
    assert!(t.rows[1][2].is_nan());
    assert_eq!(t.rows[2][2], 1e-7);
    w.finish().unwrap();
    let t = read_csv(&path).unwrap();
    assert!(t.complete);
    assert_eq!(t.header, vec!["t_star", "capsule", "x"]);
    assert_eq!(t.column("x"), Some(2));
    // a torn last line of a .partial is dropped, a bad line inside is an error
    let part = capflow::output::csv::partial_path(&d.join("b.csv"));
    std::fs::write(&part, "t_star,x\n0,1\n0.5,2\n1,").unwrap();
    assert_eq!(read_csv(&d.join("b.csv")).unwrap().rows.len(), 2);
    std::fs::write(&part, "t_star,x\n0,1\nzz,2\n1,3\n").unwrap();
    assert!(read_csv(&d.join("b.csv")).is_err());
}

#[test]
fn apng_has_the_frames_written() {
    let d = scratch("apng");
    let path = d.join("a.png");
    write_apng(&path, 7, 100, |k| {
        let mut img = Image::new(40, 20, [255, 255, 255]);
        img.fill_rect(k as i64 * 5, 0, 5, 20, [200, 0, 0]);
        Ok(img)
    })
    .unwrap();
    assert_eq!(decode_apng(&path).unwrap(), (40, 20, 7));
    // frames of another size are refused
    let err = write_apng(&d.join("b.png"), 2, 100, |k| {
        Ok(Image::new(10 + k as u32, 10, [0; 3]))
    });
    assert!(err.is_err());
    assert!(!d.join("b.png").exists());
}
