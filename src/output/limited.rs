//! Reading files with a size limit, so that a wrong path (`/dev/zero`, a multi-GB
//! file given as a scene) is refused with a message instead of filling memory.

use std::io::Read;
use std::path::Path;

/// Largest scene file read (a scene is a few kB of TOML).
pub const SCENE_BYTES: u64 = 1 << 20;
/// Largest data file read back (CSV time series, VTK files): far more than any run
/// writes, and less than filling memory.
pub const DATA_BYTES: u64 = 4 << 30;
/// Largest JSON file read (`summary.json`, `study.json`, markers).
pub const JSON_BYTES: u64 = 64 << 20;

/// The whole file, refused with `InvalidData` when it holds more than `max` bytes.
pub fn read_limited(path: &Path, max: u64) -> std::io::Result<Vec<u8>> {
    let f = std::fs::File::open(path)?;
    let mut bytes = Vec::new();
    f.take(max.saturating_add(1)).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("larger than {max} bytes, the most read for a file of this kind"),
        ));
    }
    Ok(bytes)
}

/// [`read_limited`] as UTF-8 text.
pub fn read_text_limited(path: &Path, max: u64) -> std::io::Result<String> {
    String::from_utf8(read_limited(path, max)?)
        .map_err(|_| std::io::Error::new(std::io::ErrorKind::InvalidData, "not UTF-8 text"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_over_the_limit_is_refused_and_one_at_it_read() {
        let d = std::env::temp_dir().join(format!("capflow-limited-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let p = d.join("f");
        std::fs::write(&p, b"12345").unwrap();
        assert_eq!(read_limited(&p, 5).unwrap(), b"12345");
        let e = read_limited(&p, 4).unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::InvalidData);
        std::fs::write(&p, [0xff, 0xfe]).unwrap();
        assert!(read_text_limited(&p, 5).is_err());
        #[cfg(unix)]
        assert!(read_limited(Path::new("/dev/zero"), 1 << 16).is_err());
        let _ = std::fs::remove_dir_all(&d);
    }
}
