//! The checkpoint file `checkpoint.capflow`: everything the next step of a run
//! depends on, in a compact binary form.
//!
//! Layout: the magic `CAPFLOWC`, a format number (u32), then fields in a fixed order
//! (u64 lengths, little-endian u64/f64 numbers, UTF-8 strings with their byte
//! length), then a CRC-32 of all the bytes before it. Populations are stored as
//! f64 (exact for both precisions). A 1500 x 500 lattice is 54 MB of populations;
//! the file is built in memory, written to a temporary name, fsync'ed and renamed over
//! the previous checkpoint ([`crate::output::atomic::write_bytes_durable`]), so a kill at
//! any moment leaves the previous checkpoint or the new one, never half of one.
//!
//! What it holds: program version, scene (as TOML, after command-line overrides) and
//! its hash, backend and precision, the populations with the convective-outlet
//! history, every capsule's vertices, velocities and Verlet history with the marker
//! force field in the lattice, and the writers' state (frames written, `.pvd`
//! entries, colour ranges already fixed, frames waiting for a range, the byte length
//! of `capsules.csv.partial` and the series behind `capsules.png`).

use crate::backend::{Precision, State};

use crate::domain::Fields;
use crate::ib::Stencils;
#[cfg(test)]
use crate::scene::hash_hex;
use std::path::{Path, PathBuf};

/// File name of the checkpoint inside a run's output folder.
pub const CHECKPOINT_FILE: &str = "checkpoint.capflow";
const MAGIC: &[u8; 8] = b"CAPFLOWC";
/// Bumped whenever the layout changes.
const FORMAT: u32 = 1;

/// Why a checkpoint could not be used.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// The file could not be read or written.
    #[error("{}: {action}: {source}", path.display())]
    Io {
        /// What was being done.
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// Not a capflow checkpoint, or one of another layout.
    #[error("{}: not a capflow checkpoint of format {FORMAT} ({problem})", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What was found.
        problem: String,
    },
    /// The checksum does not match: the file is damaged.
    #[error("{}: corrupt checkpoint (checksum {found:08x}, expected {expected:08x})", path.display())]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// Checksum computed over the file.
        found: u32,
        /// Checksum stored in the file.
        expected: u32,
    },
    /// Written by another capflow version.
    #[error("{}: written by capflow {found}, this is capflow {this}; finish it with that version or start again with --force", path.display())]
    Version {
        /// The file.
        path: PathBuf,
        /// Its version.
        found: String,
        /// This program's version.
        this: String,
    },
    /// It does not fit the scene, precision or backend it is resumed with.
    #[error("{}: {problem}", path.display())]
    Mismatch {
        /// The file.
        path: PathBuf,
        /// Which and how.
        problem: String,
    },
}

/// The capsule side of a checkpoint.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CapsulesState {
    /// Per capsule: vertex positions.
    pub x: Vec<Vec<[f64; 2]>>,
    /// Per capsule: vertex velocities.
    pub v: Vec<Vec<[f64; 2]>>,
    /// Per capsule: previous positions (Verlet history), if any.
    pub x_prev: Vec<Option<Vec<[f64; 2]>>>,
    /// The marker stencils and forces in the lattice.
    pub spread: Option<(Stencils, Vec<[f64; 2]>)>,
    /// Coupled steps done.
    pub steps: u64,
    /// (t*, per capsule [x_cm/d, u_cm_x/u_max, stretch]) behind `capsules.png`.
    pub series: Vec<(f64, Vec<[f64; 3]>)>,
    /// Byte length of `capsules.csv.partial` at the checkpoint.
    pub csv_bytes: u64,
    /// Rows in it.
    pub csv_rows: u64,
}

/// A frame waiting for a colour range: (index, t*, fields, outlines).
pub type PendingFrame = (u64, f64, Fields, Vec<Vec<[f64; 2]>>);

/// The output writers' state.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct WriterState {
    /// Frames written: (step, t*).
    pub frames: Vec<(u64, f64)>,
    /// Colour ranges fixed so far: (quantity name, lo, hi).
    pub ranges: Vec<(String, f64, f64)>,
    /// Entries of `fields.pvd`: (t*, part, file).
    pub pvd: Vec<(f64, u32, String)>,
    /// Frames some quantity still waits to be drawn in.
    pub pending: Vec<PendingFrame>,
}

/// Everything a resumed run starts from.
#[derive(Debug, Clone, PartialEq)]
pub struct Checkpoint {
    /// capflow version that wrote it.
    pub version: String,
    /// Hex hash of `scene_toml`.
    pub scene_hash: String,
    /// The scene as run (after overrides), TOML.
    pub scene_toml: String,
    /// Where the scene came from.
    pub source: String,
    /// "cpu" or "gpu".
    pub backend: String,
    /// Population precision.
    pub precision: Precision,
    /// Populations and step.
    pub state: State,
    /// Capsules, when the scene has any.
    pub capsules: Option<CapsulesState>,
    /// Writers.
    pub writer: WriterState,
    /// Wall time of the stepping loop so far, seconds.
    pub wall_s: f64,
    /// Time in backend steps so far, seconds.
    pub step_s: f64,
}

struct Enc(Vec<u8>);

impl Enc {
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn str(&mut self, s: &str) {
        self.u64(s.len() as u64);
        self.0.extend_from_slice(s.as_bytes());
    }
    fn f64s(&mut self, v: &[f64]) {
        self.u64(v.len() as u64);
        self.0.reserve(8 * v.len());
        for x in v {
            self.0.extend_from_slice(&x.to_le_bytes());
        }
    }
    fn u32s(&mut self, v: &[u32]) {
        self.u64(v.len() as u64);
        for x in v {
            self.0.extend_from_slice(&x.to_le_bytes());
        }
    }
    fn points(&mut self, p: &[[f64; 2]]) {
        self.f64s(p.as_flattened());
    }
    fn fields(&mut self, f: &Fields) {
        self.u64(f.nx as u64);
        self.u64(f.ny as u64);
        self.f64s(&f.drho);
        self.f64s(&f.ux);
        self.f64s(&f.uy);
    }
}

struct Dec<'a> {
    b: &'a [u8],
    at: usize,
}

/// A decoding failure: what was being read.
struct Short(&'static str);

impl<'a> Dec<'a> {
    fn take(&mut self, n: usize, what: &'static str) -> Result<&'a [u8], Short> {
        let end = self.at.checked_add(n).ok_or(Short(what))?;
        let s = self.b.get(self.at..end).ok_or(Short(what))?;
        self.at = end;
        Ok(s)
    }
    fn u64(&mut self, what: &'static str) -> Result<u64, Short> {
        let s = self.take(8, what)?;
        Ok(u64::from_le_bytes(s.try_into().expect("8 bytes")))
    }
    fn f64(&mut self, what: &'static str) -> Result<f64, Short> {
        Ok(f64::from_bits(self.u64(what)?))
    }
    fn len(&mut self, what: &'static str, size: usize) -> Result<usize, Short> {
        let n = self.u64(what)?;
        // a length longer than the rest of the file is damage, not an allocation
        let n = usize::try_from(n).map_err(|_| Short(what))?;
        if n.checked_mul(size)
            .is_none_or(|b| b > self.b.len() - self.at)
        {
            return Err(Short(what));
        }
        Ok(n)
    }
    fn str(&mut self, what: &'static str) -> Result<String, Short> {
        let n = self.len(what, 1)?;
        String::from_utf8(self.take(n, what)?.to_vec()).map_err(|_| Short(what))
    }
    fn f64s(&mut self, what: &'static str) -> Result<Vec<f64>, Short> {
        let n = self.len(what, 8)?;
        Ok(self
            .take(8 * n, what)?
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect())
    }
    fn u32s(&mut self, what: &'static str) -> Result<Vec<u32>, Short> {
        let n = self.len(what, 4)?;
        Ok(self
            .take(4 * n, what)?
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes(c.try_into().expect("4 bytes")))
            .collect())
    }
    fn points(&mut self, what: &'static str) -> Result<Vec<[f64; 2]>, Short> {
        let v = self.f64s(what)?;
        if v.len() % 2 != 0 {
            return Err(Short(what));
        }
        Ok(v.chunks_exact(2).map(|c| [c[0], c[1]]).collect())
    }
    fn fields(&mut self) -> Result<Fields, Short> {
        let nx = self.u64("fields")? as usize;
        let ny = self.u64("fields")? as usize;
        let f = Fields {
            nx,
            ny,
            drho: self.f64s("fields")?,
            ux: self.f64s("fields")?,
            uy: self.f64s("fields")?,
        };
        if nx.checked_mul(ny) != Some(f.drho.len())
            || f.ux.len() != f.drho.len()
            || f.uy.len() != f.drho.len()
        {
            return Err(Short("fields"));
        }
        Ok(f)
    }
}

impl Checkpoint {
    /// The file's bytes (checksum included).
    pub fn encode(&self) -> Vec<u8> {
        let mut e = Enc(Vec::with_capacity(
            64 + 8 * (self.state.g.len() + self.state.extra.len()),
        ));
        e.0.extend_from_slice(MAGIC);
        e.0.extend_from_slice(&FORMAT.to_le_bytes());
        e.str(&self.version);
        e.str(&self.scene_hash);
        e.str(&self.scene_toml);
        e.str(&self.source);
        e.str(&self.backend);
        e.str(match self.precision {
            Precision::F32 => "f32",
            Precision::F64 => "f64",
        });
        e.f64(self.wall_s);
        e.f64(self.step_s);
        e.u64(self.state.step);
        e.f64s(&self.state.g);
        e.f64s(&self.state.extra);
        let w = &self.writer;
        e.u64(w.frames.len() as u64);
        for (s, t) in &w.frames {
            e.u64(*s);
            e.f64(*t);
        }
        e.u64(w.ranges.len() as u64);
        for (q, lo, hi) in &w.ranges {
            e.str(q);
            e.f64(*lo);
            e.f64(*hi);
        }
        e.u64(w.pvd.len() as u64);
        for (t, part, file) in &w.pvd {
            e.f64(*t);
            e.u64(u64::from(*part));
            e.str(file);
        }
        e.u64(w.pending.len() as u64);
        for (k, t, f, outlines) in &w.pending {
            e.u64(*k);
            e.f64(*t);
            e.fields(f);
            e.u64(outlines.len() as u64);
            for o in outlines {
                e.points(o);
            }
        }
        match &self.capsules {
            None => e.u64(0),
            Some(c) => {
                e.u64(1);
                e.u64(c.x.len() as u64);
                for k in 0..c.x.len() {
                    e.points(&c.x[k]);
                    e.points(&c.v[k]);
                    match &c.x_prev[k] {
                        None => e.u64(0),
                        Some(p) => {
                            e.u64(1);
                            e.points(p);
                        }
                    }
                }
                match &c.spread {
                    None => e.u64(0),
                    Some((st, f)) => {
                        e.u64(1);
                        e.u32s(&st.start);
                        e.u32s(&st.node);
                        e.f64s(&st.weight);
                        e.points(f);
                    }
                }
                e.u64(c.steps);
                e.u64(c.series.len() as u64);
                for (t, per) in &c.series {
                    e.f64(*t);
                    e.f64s(per.as_flattened());
                }
                e.u64(c.csv_bytes);
                e.u64(c.csv_rows);
            }
        }
        let crc = crc32fast::hash(&e.0);
        e.0.extend_from_slice(&crc.to_le_bytes());
        e.0
    }

    /// Parse the bytes of a checkpoint file (`path` names it in errors). Checks the
    /// magic, format, checksum and version before anything else is read.
    pub fn decode(bytes: &[u8], path: &Path) -> Result<Self, CheckpointError> {
        let format = |problem: String| CheckpointError::Format {
            path: path.to_path_buf(),
            problem,
        };
        if bytes.len() < MAGIC.len() + 8 || &bytes[..MAGIC.len()] != MAGIC {
            return Err(format("it does not start with the capflow magic".into()));
        }
        let fmt = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
        if fmt != FORMAT {
            return Err(format(format!("it is of format {fmt}")));
        }
        let (body, tail) = bytes.split_at(bytes.len() - 4);
        let expected = u32::from_le_bytes(tail.try_into().expect("4 bytes"));
        let found = crc32fast::hash(body);
        if found != expected {
            return Err(CheckpointError::Corrupt {
                path: path.to_path_buf(),
                found,
                expected,
            });
        }
        let mut d = Dec { b: body, at: 12 };
        let short = |s: Short| format(format!("it ends inside {}", s.0));
        let version = d.str("the version").map_err(short)?;
        if version != env!("CARGO_PKG_VERSION") {
            return Err(CheckpointError::Version {
                path: path.to_path_buf(),
                found: version,
                this: env!("CARGO_PKG_VERSION").into(),
            });
        }
        Self::body(&mut d, version).map_err(short)
    }

    fn body(d: &mut Dec<'_>, version: String) -> Result<Self, Short> {
        let scene_hash = d.str("the scene hash")?;
        let scene_toml = d.str("the scene")?;
        let source = d.str("the scene source")?;
        let backend = d.str("the backend")?;
        let precision = match d.str("the precision")?.as_str() {
            "f32" => Precision::F32,
            "f64" => Precision::F64,
            _ => return Err(Short("the precision")),
        };
        let wall_s = d.f64("the timings")?;
        let step_s = d.f64("the timings")?;
        let step = d.u64("the step")?;
        let g = d.f64s("the populations")?;
        let extra = d.f64s("the outlet history")?;
        let mut w = WriterState::default();
        for _ in 0..d.len("the frames", 16)? {
            w.frames.push((d.u64("the frames")?, d.f64("the frames")?));
        }
        for _ in 0..d.len("the colour ranges", 24)? {
            w.ranges.push((
                d.str("the colour ranges")?,
                d.f64("the colour ranges")?,
                d.f64("the colour ranges")?,
            ));
        }
        for _ in 0..d.len("the pvd entries", 24)? {
            let t = d.f64("the pvd entries")?;
            let part = u32::try_from(d.u64("the pvd entries")?).map_err(|_| Short("pvd"))?;
            w.pvd.push((t, part, d.str("the pvd entries")?));
        }
        for _ in 0..d.len("the pending frames", 40)? {
            let k = d.u64("the pending frames")?;
            let t = d.f64("the pending frames")?;
            let f = d.fields()?;
            let mut outlines = Vec::new();
            for _ in 0..d.len("the outlines", 8)? {
                outlines.push(d.points("the outlines")?);
            }
            w.pending.push((k, t, f, outlines));
        }
        let capsules = match d.u64("the capsules")? {
            0 => None,
            _ => {
                let mut c = CapsulesState::default();
                for _ in 0..d.len("the capsules", 24)? {
                    c.x.push(d.points("the vertices")?);
                    c.v.push(d.points("the vertex velocities")?);
                    c.x_prev.push(match d.u64("the Verlet history")? {
                        0 => None,
                        _ => Some(d.points("the Verlet history")?),
                    });
                }
                c.spread = match d.u64("the marker forces")? {
                    0 => None,
                    _ => {
                        let st = Stencils {
                            start: d.u32s("the stencils")?,
                            node: d.u32s("the stencils")?,
                            weight: d.f64s("the stencils")?,
                        };
                        Some((st, d.points("the marker forces")?))
                    }
                };
                c.steps = d.u64("the capsule steps")?;
                for _ in 0..d.len("the series", 16)? {
                    let t = d.f64("the series")?;
                    let v = d.f64s("the series")?;
                    if v.len() % 3 != 0 {
                        return Err(Short("the series"));
                    }
                    c.series
                        .push((t, v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()));
                }
                c.csv_bytes = d.u64("the csv position")?;
                c.csv_rows = d.u64("the csv position")?;
                Some(c)
            }
        };
        if d.at != d.b.len() {
            return Err(Short("trailing bytes"));
        }
        Ok(Self {
            version,
            scene_hash,
            scene_toml,
            source,
            backend,
            precision,
            state: State { step, g, extra },
            capsules,
            writer: w,
            wall_s,
            step_s,
        })
    }

    /// Write to `dir/checkpoint.capflow` durably and atomically (the previous one
    /// stays until the new one is complete and synced).
    pub fn write(&self, dir: &Path) -> Result<(), crate::output::OutputError> {
        crate::output::atomic::write_bytes_durable(&dir.join(CHECKPOINT_FILE), &self.encode())
    }

    /// The scene hash of `dir/checkpoint.capflow`, read from its first bytes only (no
    /// checksum: enough to tell whose run a checkpoint is, not to resume it).
    pub fn peek_scene_hash(dir: &Path) -> Option<String> {
        use std::io::Read;
        let mut head = Vec::new();
        std::fs::File::open(dir.join(CHECKPOINT_FILE))
            .ok()?
            .take(4096)
            .read_to_end(&mut head)
            .ok()?;
        if head.get(..MAGIC.len()) != Some(&MAGIC[..]) {
            return None;
        }
        let mut d = Dec { b: &head, at: 12 };
        d.str("the version").ok()?;
        d.str("the scene hash").ok()
    }

    /// Read and check `dir/checkpoint.capflow` (refused when larger than the memory
    /// this process may use).
    pub fn read(dir: &Path) -> Result<Self, CheckpointError> {
        let path = dir.join(CHECKPOINT_FILE);
        let limit = crate::scene::memory::machine_memory();
        let bytes = crate::output::limited::read_limited(&path, limit).map_err(|source| {
            CheckpointError::Io {
                action: "cannot read the checkpoint",
                path: path.clone(),
                source,
            }
        })?;
        Self::decode(&bytes, &path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Checkpoint {
        let f = Fields::zeros(3, 2);
        Checkpoint {
            version: env!("CARGO_PKG_VERSION").into(),
            scene_hash: hash_hex(b"scene"),
            scene_toml: "[geometry]\n".into(),
            source: "a.toml".into(),
            backend: "cpu".into(),
            precision: Precision::F64,
            state: State {
                step: 7,
                g: vec![1.5, -0.25, f64::MIN_POSITIVE],
                extra: vec![3.0],
            },
            capsules: Some(CapsulesState {
                x: vec![vec![[1.0, 2.0], [3.0, 4.0]]],
                v: vec![vec![[0.1, 0.2], [0.3, 0.4]]],
                x_prev: vec![Some(vec![[0.9, 2.0], [2.9, 4.0]])],
                spread: Some((
                    Stencils {
                        start: vec![0, 2],
                        node: vec![4, 5],
                        weight: vec![0.5, 0.5],
                    },
                    vec![[1e-5, -2e-5]],
                )),
                steps: 7,
                series: vec![(0.0, vec![[1.0, 2.0, 3.0]])],
                csv_bytes: 120,
                csv_rows: 1,
            }),
            writer: WriterState {
                frames: vec![(0, 0.0)],
                ranges: vec![("ux".into(), -1.0, 1.0)],
                pvd: vec![(0.0, 0, "fields/field_0000.vti".into())],
                pending: vec![(0, 0.0, f, vec![vec![[1.0, 1.0]]])],
            },
            wall_s: 1.0,
            step_s: 0.5,
        }
    }

    #[test]
    fn round_trips_exactly() {
        let c = sample();
        let back = Checkpoint::decode(&c.encode(), Path::new("x")).unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn damage_and_other_versions_are_refused_by_name() {
        let bytes = sample().encode();
        let p = Path::new("x");
        let mut bad = bytes.clone();
        bad[40] ^= 1;
        assert!(matches!(
            Checkpoint::decode(&bad, p),
            Err(CheckpointError::Corrupt { .. })
        ));
        assert!(matches!(
            Checkpoint::decode(&bytes[..bytes.len() - 9], p),
            Err(CheckpointError::Corrupt { .. })
        ));
        assert!(matches!(
            Checkpoint::decode(b"PNG garbage here", p),
            Err(CheckpointError::Format { .. })
        ));
        let mut old = sample();
        old.version = "0.0.0-old".into();
        let e = Checkpoint::decode(&old.encode(), p).unwrap_err();
        assert!(e.to_string().contains("capflow 0.0.0-old"), "{e}");
    }
}
