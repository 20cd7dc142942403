//! Reading back the VTK XML files [`super::vtk`] writes: `.vti` image data (the fields
//! of a run's frames) and `.vtp` polygons (the capsule outlines), in either encoding,
//! and the `.pvd` collection's list of (t*, file). Only the subset the writers produce
//! is understood (one piece, `Float64`/`Int64`/`Int32`/`UInt8` arrays, inline ASCII or
//! appended base64 with a UInt64 header); anything else is refused with a message
//! naming the file.

use std::path::{Path, PathBuf};

use super::{OutputError, Result};
use crate::domain::Fields;

/// One named array of a VTK file, as f64 values (integers converted exactly).
#[derive(Debug, Clone, PartialEq)]
pub struct VtkArray {
    /// The array's `Name`.
    pub name: String,
    /// Components per tuple.
    pub components: usize,
    /// Values, tuple after tuple.
    pub values: Vec<f64>,
}

/// A `.vti` file read back: its size, `TimeValue` and point arrays.
#[derive(Debug, Clone, PartialEq)]
pub struct VtiImage {
    /// Nodes along x.
    pub nx: usize,
    /// Nodes along y.
    pub ny: usize,
    /// `TimeValue` (t*), when stored.
    pub time: Option<f64>,
    /// Every array of the file (point data, in file order).
    pub arrays: Vec<VtkArray>,
}

impl VtiImage {
    /// The array called `name`.
    pub fn array(&self, name: &str) -> Option<&VtkArray> {
        self.arrays.iter().find(|a| a.name == name)
    }

    /// The fields as the run had them: drho from `rho`, (u_x, u_y) from `velocity`.
    pub fn fields(&self, path: &Path) -> Result<Fields> {
        let n = self.nx * self.ny;
        let rho = self.sized("rho", 1, path)?;
        let vel = self.sized("velocity", 3, path)?;
        Ok(Fields {
            nx: self.nx,
            ny: self.ny,
            drho: rho.iter().map(|r| r - 1.0).collect(),
            ux: (0..n).map(|i| vel[3 * i]).collect(),
            uy: (0..n).map(|i| vel[3 * i + 1]).collect(),
        })
    }

    /// The solid mask (all fluid when the file has no `solid` array).
    pub fn solid(&self) -> Vec<bool> {
        match self.array("solid") {
            Some(a) if a.values.len() == self.nx * self.ny => {
                a.values.iter().map(|v| *v != 0.0).collect()
            }
            _ => vec![false; self.nx * self.ny],
        }
    }

    /// `pressure` (p - p0 of the run, lattice units).
    pub fn pressure(&self, path: &Path) -> Result<&[f64]> {
        self.sized("pressure", 1, path)
    }

    fn sized(&self, name: &str, comps: usize, path: &Path) -> Result<&[f64]> {
        let a = self
            .array(name)
            .ok_or_else(|| OutputError::unreadable(path, format!("no `{name}` array")))?;
        if a.values.len() != comps * self.nx * self.ny {
            return Err(OutputError::unreadable(
                path,
                format!(
                    "`{name}` holds {} values, not {comps} x {} x {}",
                    a.values.len(),
                    self.nx,
                    self.ny
                ),
            ));
        }
        Ok(&a.values)
    }
}

/// Read a `.vti` file.
pub fn read_vti(path: &Path) -> Result<VtiImage> {
    let text = read(path)?;
    let tag = open_tag(&text, "ImageData")
        .ok_or_else(|| OutputError::unreadable(path, "no <ImageData> element"))?;
    let ext: Vec<i64> = attr(tag, "WholeExtent")
        .map(|s| {
            s.split_whitespace()
                .filter_map(|v| v.parse().ok())
                .collect()
        })
        .unwrap_or_default();
    if ext.len() != 6 || ext[0] != 0 || ext[2] != 0 || ext[1] < 0 || ext[3] < 0 {
        return Err(OutputError::unreadable(path, "cannot read WholeExtent"));
    }
    let (nx, ny) = (ext[1] as usize + 1, ext[3] as usize + 1);
    let mut arrays = parse_arrays(&text, path)?;
    let time = arrays
        .iter()
        .position(|a| a.name == "TimeValue")
        .map(|k| arrays.remove(k))
        .and_then(|a| a.values.first().copied());
    Ok(VtiImage {
        nx,
        ny,
        time,
        arrays,
    })
}

/// Read the closed polygons of a `.vtp` file (one per capsule, in order), lattice
/// coordinates.
pub fn read_vtp_polygons(path: &Path) -> Result<Vec<Vec<[f64; 2]>>> {
    let text = read(path)?;
    let arrays = parse_arrays(&text, path)?;
    let get = |name: &str| {
        arrays
            .iter()
            .find(|a| a.name == name)
            .ok_or_else(|| OutputError::unreadable(path, format!("no `{name}` array")))
    };
    let points = get("Points")?;
    let conn = get("connectivity")?;
    let offsets = get("offsets")?;
    let mut polys = Vec::new();
    let mut start = 0usize;
    for end in &offsets.values {
        let end = *end as usize;
        if end < start || end > conn.values.len() {
            return Err(OutputError::unreadable(path, "offsets out of range"));
        }
        let mut poly = Vec::with_capacity(end - start);
        for c in &conn.values[start..end] {
            let p = *c as usize;
            if 3 * p + 1 >= points.values.len() {
                return Err(OutputError::unreadable(path, "connectivity out of range"));
            }
            poly.push([points.values[3 * p], points.values[3 * p + 1]]);
        }
        polys.push(poly);
        start = end;
    }
    Ok(polys)
}

/// The (t*, file) entries of a `.pvd` collection, files resolved against its folder,
/// in file order.
pub fn read_pvd(path: &Path) -> Result<Vec<(f64, PathBuf)>> {
    let text = read(path)?;
    let dir = path.parent().unwrap_or(Path::new(""));
    let mut out = Vec::new();
    for line in text.lines().filter(|l| l.contains("<DataSet")) {
        let t = attr(line, "timestep").and_then(|s| s.parse::<f64>().ok());
        let f = attr(line, "file");
        match (t, f) {
            (Some(t), Some(f)) => out.push((t, dir.join(unescape(f)))),
            _ => {
                return Err(OutputError::unreadable(
                    path,
                    format!("cannot parse entry {line:?}"),
                ))
            }
        }
    }
    Ok(out)
}

fn read(path: &Path) -> Result<String> {
    super::limited::read_text_limited(path, super::limited::DATA_BYTES)
        .map_err(|e| OutputError::io("read", path, e))
}

fn unescape(s: &str) -> String {
    s.replace("&quot;", "\"")
        .replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&amp;", "&")
}

/// The text of the first `<name ...>` opening tag.
fn open_tag<'a>(text: &'a str, name: &str) -> Option<&'a str> {
    let start = text.find(&format!("<{name} "))?;
    let end = text[start..].find('>')? + start;
    Some(&text[start..end])
}

/// Value of attribute `name` in a tag's text.
fn attr<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let key = format!(" {name}=\"");
    let start = tag.find(&key)? + key.len();
    let end = tag[start..].find('"')? + start;
    Some(&tag[start..end])
}

/// Every `<DataArray>` of the file, decoded.
fn parse_arrays(text: &str, path: &Path) -> Result<Vec<VtkArray>> {
    let appended = text.find("<AppendedData").and_then(|a| {
        let us = text[a..].find('_')? + a + 1;
        let end = text[us..]
            .find(|c: char| c.is_whitespace() || c == '<')
            .map_or(text.len(), |e| e + us);
        Some(&text[us..end])
    });
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(k) = rest.find("<DataArray ") {
        let after = &rest[k..];
        let close = after
            .find('>')
            .ok_or_else(|| OutputError::unreadable(path, "unterminated <DataArray>"))?;
        let tag = &after[..close];
        let bad = |what: &str| OutputError::unreadable(path, format!("DataArray: {what}"));
        let name = attr(tag, "Name").ok_or_else(|| bad("no Name"))?.to_string();
        let ty = attr(tag, "type").ok_or_else(|| bad("no type"))?;
        let comps = attr(tag, "NumberOfComponents")
            .map_or(Some(1), |s| s.parse().ok())
            .ok_or_else(|| bad("bad NumberOfComponents"))?;
        let values = match attr(tag, "format") {
            Some("ascii") => {
                let body = &after[close + 1..];
                let end = body
                    .find("</DataArray>")
                    .ok_or_else(|| bad("unterminated ascii data"))?;
                body[..end]
                    .split_whitespace()
                    .map(|v| v.parse::<f64>())
                    .collect::<std::result::Result<Vec<_>, _>>()
                    .map_err(|_| bad(&format!("`{name}`: a value is not a number")))?
            }
            Some("appended") => {
                let data = appended.ok_or_else(|| bad("appended data missing"))?;
                let off: usize = attr(tag, "offset")
                    .and_then(|s| s.parse().ok())
                    .ok_or_else(|| bad("bad offset"))?;
                let bytes = appended_block(data, off)
                    .ok_or_else(|| bad(&format!("`{name}`: bad block")))?;
                decode(ty, &bytes).ok_or_else(|| bad(&format!("`{name}`: type {ty}")))?
            }
            other => return Err(bad(&format!("format {other:?} not supported"))),
        };
        out.push(VtkArray {
            name,
            components: comps,
            values,
        });
        rest = &after[close..];
    }
    Ok(out)
}

/// The data bytes of the appended block starting `off` base64 characters in.
fn appended_block(data: &str, off: usize) -> Option<Vec<u8>> {
    let head = base64_decode(data.get(off..off + 12)?)?;
    let n = u64::from_le_bytes(head.get(..8)?.try_into().ok()?) as usize;
    let chars = (8 + n).div_ceil(3) * 4;
    let block = base64_decode(data.get(off..off + chars)?)?;
    Some(block.get(8..8 + n)?.to_vec())
}

fn decode(ty: &str, b: &[u8]) -> Option<Vec<f64>> {
    macro_rules! le {
        ($t:ty, $n:expr) => {
            b.chunks_exact($n)
                .map(|c| <$t>::from_le_bytes(c.try_into().unwrap()) as f64)
                .collect()
        };
    }
    Some(match ty {
        "Float64" => le!(f64, 8),
        "Float32" => le!(f32, 4),
        "Int64" => le!(i64, 8),
        "Int32" => le!(i32, 4),
        "UInt8" => b.iter().map(|v| *v as f64).collect(),
        _ => return None,
    })
}

/// Standard base64 with padding (the inverse of [`super::vtk::base64_into`]).
pub fn base64_decode(s: &str) -> Option<Vec<u8>> {
    let val = |c: u8| -> Option<u32> {
        Some(match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            _ => return None,
        } as u32)
    };
    let s = s.as_bytes();
    if !s.len().is_multiple_of(4) {
        return None;
    }
    let mut out = Vec::with_capacity(s.len() / 4 * 3);
    for q in s.chunks(4) {
        let pad = q.iter().rev().take_while(|c| **c == b'=').count();
        let mut n = 0u32;
        for (k, c) in q.iter().enumerate() {
            n |= if k >= 4 - pad { 0 } else { val(*c)? } << (18 - 6 * k);
        }
        let bytes = [(n >> 16) as u8, (n >> 8) as u8, n as u8];
        out.extend_from_slice(&bytes[..3 - pad.min(2)]);
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_round_trips() {
        for raw in [
            &b""[..],
            b"f",
            b"fo",
            b"foo",
            b"foob",
            b"fooba",
            b"\x00\xff\x10",
        ] {
            let mut s = String::new();
            super::super::vtk::base64_into(raw, &mut s);
            assert_eq!(base64_decode(&s).unwrap(), raw);
        }
        assert!(base64_decode("Zm9").is_none());
    }
}
