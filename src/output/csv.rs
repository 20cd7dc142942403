//! Time-series CSV files (a header line, then one row per output step).
//!
//! **Approach.** A series grows while the run goes, and a killed run should keep the
//! rows it had, while a file under its final name should always be complete. So rows
//! go to `<name>.partial` (e.g. `capsules.csv.partial`) next to the final path, each
//! row written with a single `write` call straight to the file (no user-space buffer)
//! so it reaches the OS at once and is never torn by a kill. [`CsvWriter::finish`]
//! renames it to `<name>`: a file with the final name is a finished series, a
//! `.partial` one is the series of a run that stopped early, complete row by row.
//! [`CsvWriter::resume`] continues a series after a restart from a checkpoint.
//!
//! Numbers are written with Rust's shortest round-trip formatting, so they read back
//! exactly; non-finite values as `nan`, `inf`, `-inf`.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use super::atomic::{ensure_dir, write_bytes_atomic};
use super::{OutputError, Result};

/// A numeric CSV series read back: the header and the rows (as written by
/// [`CsvWriter::row`]; `nan`, `inf`, `-inf` read as such).
#[derive(Debug, Clone, PartialEq)]
pub struct CsvTable {
    /// Column names.
    pub header: Vec<String>,
    /// Rows, each as long as the header.
    pub rows: Vec<Vec<f64>>,
    /// False when read from `<name>.partial` (the series of a run that stopped early).
    pub complete: bool,
}

impl CsvTable {
    /// Index of column `name`.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }
}

/// Read a numeric series written by [`CsvWriter`]: `path`, or when it is missing its
/// `.partial` (then [`CsvTable::complete`] is false). A torn last line is dropped; a
/// row that is not numbers is an error naming the file and line.
pub fn read_csv(path: &Path) -> Result<CsvTable> {
    let (source, complete) = if path.exists() {
        (path.to_path_buf(), true)
    } else {
        (partial_path(path), false)
    };
    let text = super::limited::read_text_limited(&source, super::limited::DATA_BYTES)
        .map_err(|e| OutputError::io("read", &source, e))?;
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .ok_or_else(|| OutputError::unreadable(&source, "empty file, no header"))?
        .split(',')
        .map(|h| h.trim().to_string())
        .collect();
    let mut rows = Vec::new();
    let torn_ok = !complete || !text.ends_with('\n');
    let n = text.lines().count();
    for (k, line) in lines.enumerate() {
        let cells: Vec<&str> = line.split(',').collect();
        let parsed: Option<Vec<f64>> = (cells.len() == header.len())
            .then(|| cells.iter().map(|c| c.trim().parse::<f64>().ok()).collect())
            .flatten();
        match parsed {
            Some(r) => rows.push(r),
            None if k + 2 == n && torn_ok => {}
            None => {
                return Err(OutputError::unreadable(
                    &source,
                    format!("line {}: {line:?} is not {} numbers", k + 2, header.len()),
                ))
            }
        }
    }
    Ok(CsvTable {
        header,
        rows,
        complete,
    })
}

/// Appends rows to `<path>.partial`, renamed to `path` by [`CsvWriter::finish`].
#[derive(Debug)]
pub struct CsvWriter {
    path: PathBuf,
    partial: PathBuf,
    file: File,
    columns: usize,
    rows: usize,
}

/// `<path>.partial`.
pub fn partial_path(path: &Path) -> PathBuf {
    let mut s = path.as_os_str().to_owned();
    s.push(".partial");
    PathBuf::from(s)
}

/// One CSV field, quoted when it holds a comma, quote or newline.
fn field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// A number as written in rows.
pub fn format_number(v: f64) -> String {
    if v.is_nan() {
        "nan".into()
    } else if v.is_infinite() {
        if v > 0.0 { "inf" } else { "-inf" }.into()
    } else if v == 0.0 || (1e-4..1e15).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

fn header_line(header: &[&str]) -> String {
    let mut s = header
        .iter()
        .map(|h| field(h))
        .collect::<Vec<_>>()
        .join(",");
    s.push('\n');
    s
}

impl CsvWriter {
    /// Start a new series at `path` with the given column names (replacing an older
    /// `.partial`). Missing folders are created.
    pub fn create(path: impl Into<PathBuf>, header: &[&str]) -> Result<Self> {
        let path = path.into();
        Self::start(path, header, String::new(), 0)
    }

    fn start(path: PathBuf, header: &[&str], rows_text: String, rows: usize) -> Result<Self> {
        if header.is_empty() {
            return Err(OutputError::invalid(
                &path,
                "a CSV needs at least one column",
            ));
        }
        let partial = partial_path(&path);
        if let Some(parent) = partial.parent() {
            ensure_dir(parent)?;
        }
        let mut text = header_line(header);
        text.push_str(&rows_text);
        write_bytes_atomic(&partial, text.as_bytes())?;
        let file = OpenOptions::new()
            .append(true)
            .open(&partial)
            .map_err(|e| OutputError::io("open", &partial, e))?;
        Ok(Self {
            path,
            partial,
            file,
            columns: header.len(),
            rows,
        })
    }

    /// Continue a series after a restart: the rows of `<path>.partial` (or, when there
    /// is none, of a finished `path`) whose first column is not after `keep_until` are
    /// kept, later ones dropped (they will be computed again). The header must match.
    /// With neither file present this is [`CsvWriter::create`].
    pub fn resume(path: impl Into<PathBuf>, header: &[&str], keep_until: f64) -> Result<Self> {
        let path = path.into();
        let partial = partial_path(&path);
        let source = if partial.exists() {
            partial
        } else if path.exists() {
            path.clone()
        } else {
            return Self::create(path, header);
        };
        let text = super::limited::read_text_limited(&source, super::limited::DATA_BYTES)
            .map_err(|e| OutputError::io("read", &source, e))?;
        let mut lines = text.lines();
        let want = header_line(header);
        if lines.next().map(|l| format!("{l}\n")) != Some(want.clone()) {
            return Err(OutputError::unreadable(
                &source,
                format!("its header is not {:?}", want.trim_end()),
            ));
        }
        let mut kept = String::new();
        let mut rows = 0;
        for line in lines {
            let Some(first) = line.split(',').next() else {
                continue;
            };
            // a torn last line or a later time is dropped
            let ok = line.split(',').count() == header.len()
                && first.trim().parse::<f64>().is_ok_and(|t| t <= keep_until);
            if ok {
                kept.push_str(line);
                kept.push('\n');
                rows += 1;
            }
        }
        Self::start(path, header, kept, rows)
    }

    /// The byte length of `<path>.partial` after syncing it to disk: where
    /// [`CsvWriter::reopen`] continues after a restart from a checkpoint.
    pub fn position(&self) -> Result<u64> {
        self.file
            .sync_data()
            .map_err(|e| OutputError::io("flush", &self.partial, e))?;
        self.file
            .metadata()
            .map(|m| m.len())
            .map_err(|e| OutputError::io("read the length of", &self.partial, e))
    }

    /// Continue `<path>.partial` from a checkpoint: cut it back to `bytes` (as
    /// [`CsvWriter::position`] gave them, with `rows` rows), dropping rows written
    /// after the checkpoint, and append from there. The header must match; a file
    /// shorter than `bytes` (rows lost) is an error.
    pub fn reopen(
        path: impl Into<PathBuf>,
        header: &[&str],
        bytes: u64,
        rows: usize,
    ) -> Result<Self> {
        let path = path.into();
        let partial = partial_path(&path);
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .open(&partial)
            .map_err(|e| OutputError::io("open", &partial, e))?;
        let len = file
            .metadata()
            .map_err(|e| OutputError::io("read the length of", &partial, e))?
            .len();
        if len < bytes {
            return Err(OutputError::invalid(
                &partial,
                format!("it holds {len} bytes, the checkpoint needs {bytes}: rows were lost"),
            ));
        }
        let mut head = String::new();
        {
            use std::io::{BufRead, BufReader};
            BufReader::new(&file)
                .read_line(&mut head)
                .map_err(|e| OutputError::io("read", &partial, e))?;
        }
        if head != header_line(header) {
            return Err(OutputError::invalid(
                &partial,
                format!("its header is not {:?}", header_line(header).trim_end()),
            ));
        }
        file.set_len(bytes)
            .map_err(|e| OutputError::io("cut back", &partial, e))?;
        drop(file);
        let file = OpenOptions::new()
            .append(true)
            .open(&partial)
            .map_err(|e| OutputError::io("open", &partial, e))?;
        Ok(Self {
            path,
            partial,
            file,
            columns: header.len(),
            rows,
        })
    }

    /// Append a row of numbers (as many as columns), written through at once.
    pub fn row(&mut self, values: &[f64]) -> Result<()> {
        let cells: Vec<String> = values.iter().map(|v| format_number(*v)).collect();
        self.write_cells(&cells)
    }

    /// Append a row of text cells (quoted where needed).
    pub fn row_text(&mut self, cells: &[&str]) -> Result<()> {
        let cells: Vec<String> = cells.iter().map(|c| field(c)).collect();
        self.write_cells(&cells)
    }

    fn write_cells(&mut self, cells: &[String]) -> Result<()> {
        if cells.len() != self.columns {
            return Err(OutputError::invalid(
                &self.partial,
                format!(
                    "a row of {} values for {} columns",
                    cells.len(),
                    self.columns
                ),
            ));
        }
        let mut line = cells.join(",");
        line.push('\n');
        self.file
            .write_all(line.as_bytes())
            .map_err(|e| OutputError::io("append a row to", &self.partial, e))?;
        self.rows += 1;
        Ok(())
    }

    /// Rows written so far (kept rows of a resumed series included).
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// The final path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Where rows go until [`CsvWriter::finish`].
    pub fn partial(&self) -> &Path {
        &self.partial
    }

    /// Flush and rename `<path>.partial` to `path`; returns `path`.
    pub fn finish(self) -> Result<PathBuf> {
        self.file
            .sync_data()
            .map_err(|e| OutputError::io("flush", &self.partial, e))?;
        drop(self.file);
        std::fs::rename(&self.partial, &self.path)
            .map_err(|e| OutputError::io("rename into", &self.path, e))?;
        Ok(self.path)
    }
}
