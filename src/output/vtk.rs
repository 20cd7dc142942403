//! VTK XML files for ParaView: `.vti` image data of the fields, `.vtp` polygons of the
//! capsule membranes, and a `.pvd` collection that lists a time series.
//!
//! Coordinates are lattice units: node (x, y) is the point (x, y, 0), spacing 1, so
//! the membranes of the `.vtp` files sit on the `.vti` fields. Point data of a `.vti`:
//! `rho` (1 + drho), `velocity` (u_x, u_y, 0), `pressure` (p - p0 with
//! p = cs^2 rho) and `solid` (UInt8, 1 on solid nodes); `TimeValue` (t*) as field data
//! when given. All floating-point arrays are Float64, so values round-trip exactly.
//!
//! Encodings ([`VtkEncoding`]): `Ascii` (inline text, for reading by eye and small
//! lattices) or `Binary` (the default: raw little-endian arrays in an
//! `<AppendedData encoding="base64">` section, so the file stays well-formed XML).
//! In the binary form every array is one base64 stream of an 8-byte (UInt64,
//! `header_type="UInt64"`) byte count followed by the data, and each DataArray's
//! `offset` counts base64 characters from the character after the `_` marker.

use std::fmt::Write as _;
use std::io::Write;
use std::path::{Path, PathBuf};

use super::atomic::write_atomic;
use super::{OutputError, Result};
use crate::domain::Fields;
use crate::lattice::units::Units;

/// How the arrays are stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VtkEncoding {
    /// Inline ASCII (`format="ascii"`), full precision.
    Ascii,
    /// Appended base64 binary (`format="appended"`, `encoding="base64"`).
    #[default]
    Binary,
}

/// Typed array data.
enum Data<'a> {
    F64(&'a [f64]),
    I64(&'a [i64]),
    I32(&'a [i32]),
    U8(&'a [u8]),
}

impl Data<'_> {
    fn vtk_type(&self) -> &'static str {
        match self {
            Data::F64(_) => "Float64",
            Data::I64(_) => "Int64",
            Data::I32(_) => "Int32",
            Data::U8(_) => "UInt8",
        }
    }

    fn bytes(&self) -> Vec<u8> {
        match self {
            Data::F64(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Data::I64(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Data::I32(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Data::U8(v) => v.to_vec(),
        }
    }

    fn ascii(&self, out: &mut String, per_line: usize) {
        let per_line = per_line.max(1);
        macro_rules! emit {
            ($v:expr, $fmt:literal) => {
                for (k, x) in $v.iter().enumerate() {
                    out.push_str(if k % per_line == 0 {
                        "\n          "
                    } else {
                        " "
                    });
                    let _ = write!(out, $fmt, x);
                }
            };
        }
        match self {
            Data::F64(v) => emit!(v, "{:e}"),
            Data::I64(v) => emit!(v, "{}"),
            Data::I32(v) => emit!(v, "{}"),
            Data::U8(v) => emit!(v, "{}"),
        }
        out.push_str("\n        ");
    }
}

/// Builds the XML text of one VTK file, collecting appended data as it goes.
struct Doc {
    enc: VtkEncoding,
    xml: String,
    appended: String,
}

impl Doc {
    fn new(kind: &str, enc: VtkEncoding) -> Self {
        let mut xml = String::from("<?xml version=\"1.0\"?>\n");
        let _ = writeln!(
            xml,
            "<VTKFile type=\"{kind}\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">"
        );
        Self {
            enc,
            xml,
            appended: String::new(),
        }
    }

    fn line(&mut self, indent: usize, s: &str) {
        for _ in 0..indent {
            self.xml.push_str("  ");
        }
        self.xml.push_str(s);
        self.xml.push('\n');
    }

    /// One DataArray element.
    fn array(&mut self, indent: usize, name: &str, comps: usize, data: Data) {
        let pad = "  ".repeat(indent);
        let head = format!(
            "{pad}<DataArray type=\"{}\" Name=\"{name}\" NumberOfComponents=\"{comps}\"",
            data.vtk_type()
        );
        match self.enc {
            VtkEncoding::Ascii => {
                self.xml.push_str(&head);
                self.xml.push_str(" format=\"ascii\">");
                data.ascii(&mut self.xml, if comps > 1 { comps } else { 6 });
                self.xml.push_str(&pad);
                self.xml.push_str("</DataArray>\n");
            }
            VtkEncoding::Binary => {
                let offset = self.appended.len();
                let bytes = data.bytes();
                let mut block = (bytes.len() as u64).to_le_bytes().to_vec();
                block.extend_from_slice(&bytes);
                base64_into(&block, &mut self.appended);
                let _ = writeln!(self.xml, "{head} format=\"appended\" offset=\"{offset}\"/>");
            }
        }
    }

    fn finish(mut self) -> String {
        if !self.appended.is_empty() {
            self.xml
                .push_str("  <AppendedData encoding=\"base64\">\n   _");
            self.xml.push_str(&self.appended);
            self.xml.push_str("\n  </AppendedData>\n");
        }
        self.xml.push_str("</VTKFile>\n");
        self.xml
    }
}

const B64: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

/// Standard base64 (RFC 4648, with padding), appended to `out`.
pub fn base64_into(bytes: &[u8], out: &mut String) {
    out.reserve(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        out.push(B64[(n >> 18) as usize & 63] as char);
        out.push(B64[(n >> 12) as usize & 63] as char);
        out.push(if chunk.len() > 1 {
            B64[(n >> 6) as usize & 63] as char
        } else {
            '='
        });
        out.push(if chunk.len() > 2 {
            B64[n as usize & 63] as char
        } else {
            '='
        });
    }
}

fn time_field(doc: &mut Doc, time: Option<f64>) {
    if let Some(t) = time {
        doc.line(2, "<FieldData>");
        doc.line(
            3,
            &format!(
                "<DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" format=\"ascii\">{t:e}</DataArray>"
            ),
        );
        doc.line(2, "</FieldData>");
    }
}

fn write_text(path: &Path, text: &str) -> Result<()> {
    write_atomic(path, |w| {
        w.write_all(text.as_bytes())
            .map_err(|e| OutputError::io("write temporary file for", path, e))
    })
}

/// Write the fields as VTK image data (`.vti`), atomically.
///
/// `solid`: the solid mask (None: all fluid); `p0`: the reference pressure subtracted
/// in the `pressure` array (absolute lattice pressure, e.g. cs^2 for rho0 = 1); `time`:
/// t*, stored as `TimeValue`.
pub fn write_vti(
    path: &Path,
    fields: &Fields,
    solid: Option<&[bool]>,
    p0: f64,
    time: Option<f64>,
    enc: VtkEncoding,
) -> Result<()> {
    write_vti_with(path, fields, solid, p0, time, enc, &[])
}

/// An extra point array for [`write_vti_with`]: name, components, values (tuple after
/// tuple, `components * nx * ny` of them).
pub type ExtraArray<'a> = (&'a str, usize, &'a [f64]);

/// [`write_vti`] with extra Float64 point arrays after the standard ones (e.g. the
/// study's relative velocity u - u_NoC).
pub fn write_vti_with(
    path: &Path,
    fields: &Fields,
    solid: Option<&[bool]>,
    p0: f64,
    time: Option<f64>,
    enc: VtkEncoding,
    extra: &[ExtraArray],
) -> Result<()> {
    let (nx, ny) = (fields.nx, fields.ny);
    let n = nx * ny;
    if n == 0 {
        return Err(OutputError::invalid(path, "the lattice is empty"));
    }
    if fields.drho.len() != n || fields.ux.len() != n || fields.uy.len() != n {
        return Err(OutputError::invalid(
            path,
            format!("field arrays do not hold {nx} x {ny} values"),
        ));
    }
    if solid.is_some_and(|s| s.len() != n) {
        return Err(OutputError::invalid(
            path,
            "the solid mask does not match the lattice size",
        ));
    }
    let rho: Vec<f64> = fields.drho.iter().map(|d| 1.0 + d).collect();
    let p: Vec<f64> = fields
        .drho
        .iter()
        .map(|d| Units::pressure(*d) - p0)
        .collect();
    let mut vel = Vec::with_capacity(3 * n);
    for i in 0..n {
        vel.extend_from_slice(&[fields.ux[i], fields.uy[i], 0.0]);
    }
    for (name, comps, v) in extra {
        if v.len() != comps * n || *comps == 0 {
            return Err(OutputError::invalid(
                path,
                format!("array `{name}` does not hold {comps} x {nx} x {ny} values"),
            ));
        }
    }
    let mask: Vec<u8> = match solid {
        Some(s) => s.iter().map(|b| *b as u8).collect(),
        None => vec![0; n],
    };

    let extent = format!("0 {} 0 {} 0 0", nx - 1, ny - 1);
    let mut doc = Doc::new("ImageData", enc);
    doc.line(
        1,
        &format!("<ImageData WholeExtent=\"{extent}\" Origin=\"0 0 0\" Spacing=\"1 1 1\">"),
    );
    time_field(&mut doc, time);
    doc.line(2, &format!("<Piece Extent=\"{extent}\">"));
    doc.line(3, "<PointData Scalars=\"pressure\" Vectors=\"velocity\">");
    doc.array(4, "rho", 1, Data::F64(&rho));
    doc.array(4, "velocity", 3, Data::F64(&vel));
    doc.array(4, "pressure", 1, Data::F64(&p));
    doc.array(4, "solid", 1, Data::U8(&mask));
    for (name, comps, v) in extra {
        doc.array(4, name, *comps, Data::F64(v));
    }
    doc.line(3, "</PointData>");
    doc.line(3, "<CellData>");
    doc.line(3, "</CellData>");
    doc.line(2, "</Piece>");
    doc.line(1, "</ImageData>");
    write_text(path, &doc.finish())
}

/// Write closed polygons (one per capsule: its membrane vertices in order, lattice
/// coordinates) as VTK PolyData (`.vtp`), atomically. Capsule k gets `capsule_id` k
/// on its cell and its points; `time` (t*) is stored as `TimeValue`.
pub fn write_vtp<P: AsRef<[[f64; 2]]>>(
    path: &Path,
    capsules: &[P],
    time: Option<f64>,
    enc: VtkEncoding,
) -> Result<()> {
    let mut points = Vec::new();
    let mut point_id = Vec::new();
    let mut conn = Vec::new();
    let mut offsets = Vec::new();
    let mut cell_id = Vec::new();
    for (k, cap) in capsules.iter().enumerate() {
        let verts = cap.as_ref();
        if verts.len() < 3 {
            return Err(OutputError::invalid(
                path,
                format!(
                    "capsule {} has {} vertices, a polygon needs 3",
                    k + 1,
                    verts.len()
                ),
            ));
        }
        for v in verts {
            conn.push((points.len() / 3) as i64);
            points.extend_from_slice(&[v[0], v[1], 0.0]);
            point_id.push(k as i32);
        }
        offsets.push(conn.len() as i64);
        cell_id.push(k as i32);
    }
    let np = points.len() / 3;
    let mut doc = Doc::new("PolyData", enc);
    doc.line(1, "<PolyData>");
    time_field(&mut doc, time);
    doc.line(
        2,
        &format!(
            "<Piece NumberOfPoints=\"{np}\" NumberOfVerts=\"0\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"{}\">",
            cell_id.len()
        ),
    );
    doc.line(3, "<PointData Scalars=\"capsule_id\">");
    doc.array(4, "capsule_id", 1, Data::I32(&point_id));
    doc.line(3, "</PointData>");
    doc.line(3, "<CellData Scalars=\"capsule_id\">");
    doc.array(4, "capsule_id", 1, Data::I32(&cell_id));
    doc.line(3, "</CellData>");
    doc.line(3, "<Points>");
    doc.array(4, "Points", 3, Data::F64(&points));
    doc.line(3, "</Points>");
    doc.line(3, "<Polys>");
    doc.array(4, "connectivity", 1, Data::I64(&conn));
    doc.array(4, "offsets", 1, Data::I64(&offsets));
    doc.line(3, "</Polys>");
    doc.line(2, "</Piece>");
    doc.line(1, "</PolyData>");
    write_text(path, &doc.finish())
}

/// A ParaView collection (`.pvd`) listing a time series, rewritten atomically after
/// every [`PvdWriter::add`], so it always lists exactly the files written so far.
/// Open the `.pvd` in ParaView to get the sequence with its times (t*).
#[derive(Debug, Clone)]
pub struct PvdWriter {
    path: PathBuf,
    entries: Vec<(f64, u32, String)>,
}

impl PvdWriter {
    /// A collection to be written at `path` (nothing is written yet).
    pub fn new(path: impl Into<PathBuf>) -> Self {
        Self {
            path: path.into(),
            entries: Vec::new(),
        }
    }

    /// Continue a collection after a restart: the entries of an existing file at
    /// `path` (as this writer writes them) with a timestep not after `keep_until`.
    /// A missing file starts an empty collection.
    pub fn resume(path: impl Into<PathBuf>, keep_until: f64) -> Result<Self> {
        let path = path.into();
        let text = match super::limited::read_text_limited(&path, super::limited::DATA_BYTES) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
            Err(e) => return Err(OutputError::io("read", &path, e)),
        };
        let attr = |line: &str, name: &str| -> Option<String> {
            let key = format!("{name}=\"");
            let start = line.find(&key)? + key.len();
            let end = line[start..].find('"')? + start;
            Some(line[start..end].to_string())
        };
        let mut entries = Vec::new();
        for line in text.lines().filter(|l| l.contains("<DataSet")) {
            let bad = || OutputError::invalid(&path, format!("cannot parse entry {line:?}"));
            let t: f64 = attr(line, "timestep")
                .and_then(|s| s.parse().ok())
                .ok_or_else(bad)?;
            let part: u32 = attr(line, "part").and_then(|s| s.parse().ok()).unwrap_or(0);
            let file = attr(line, "file").ok_or_else(bad)?;
            if t <= keep_until {
                entries.push((t, part, xml_unescape(&file)));
            }
        }
        Ok(Self { path, entries })
    }

    /// The entries listed: (t*, part, file relative to the collection's folder), e.g.
    /// for a checkpoint.
    pub fn entries(&self) -> &[(f64, u32, String)] {
        &self.entries
    }

    /// A collection at `path` listing `entries` (as [`PvdWriter::entries`] gave them),
    /// written at once, so a file left with later entries by a killed run is cut back.
    pub fn with_entries(
        path: impl Into<PathBuf>,
        entries: Vec<(f64, u32, String)>,
    ) -> Result<Self> {
        let w = Self {
            path: path.into(),
            entries,
        };
        w.write()?;
        Ok(w)
    }

    /// The collection's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Number of entries.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether it lists nothing yet.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// List `file` at time `t` (t*) and rewrite the collection.
    pub fn add(&mut self, t: f64, file: &Path) -> Result<()> {
        self.add_part(t, 0, file)
    }

    /// List `file` as part `part` of time `t` (several parts of one time, e.g. the
    /// fields and the capsules, form a multiblock data set in ParaView), and rewrite
    /// the collection. A file inside the collection's folder is listed relative to it.
    pub fn add_part(&mut self, t: f64, part: u32, file: &Path) -> Result<()> {
        let dir = self.path.parent().unwrap_or(Path::new(""));
        let rel = file.strip_prefix(dir).unwrap_or(file);
        self.entries
            .push((t, part, rel.to_string_lossy().replace('\\', "/")));
        self.write()
    }

    /// Write the collection as it stands, atomically.
    pub fn write(&self) -> Result<()> {
        let mut s = String::from("<?xml version=\"1.0\"?>\n");
        s.push_str("<VTKFile type=\"Collection\" version=\"1.0\" byte_order=\"LittleEndian\">\n");
        s.push_str("  <Collection>\n");
        for (t, part, file) in &self.entries {
            let _ = writeln!(
                s,
                "    <DataSet timestep=\"{t}\" group=\"\" part=\"{part}\" file=\"{}\"/>",
                xml_escape(file)
            );
        }
        s.push_str("  </Collection>\n</VTKFile>\n");
        write_text(&self.path, &s)
    }
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('"', "&quot;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn xml_unescape(s: &str) -> String {
    s.replace("&quot;", "\"")
        .replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&amp;", "&")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc4648_vectors() {
        for (raw, enc) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            let mut s = String::new();
            base64_into(raw.as_bytes(), &mut s);
            assert_eq!(s, enc);
        }
    }
}
