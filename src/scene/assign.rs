//! `--set KEY=VALUE`: a scene key changed from the command line for every scene of a
//! study (`capsules.traction=outside`, `geometry.length_over_l=3`), applied to the
//! scene's TOML before it is parsed, so that it is validated like a key in the file.

use super::{parse, Scene, SceneError};
use std::path::Path;

/// One `KEY=VALUE`: a dotted key and a TOML value (a bare word is a string).
#[derive(Debug, Clone, PartialEq)]
pub struct Assignment {
    /// Dotted key, e.g. `capsules.traction`.
    pub key: String,
    /// The value as TOML.
    pub value: toml::Value,
}

impl std::fmt::Display for Assignment {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}={}", self.key, self.value)
    }
}

/// Parse `KEY=VALUE` (clap's value parser for `--set`): VALUE is read as TOML
/// (`1e-3`, `true`, `[0.0, 5.0]`, `"text"`), and as a string when it is not TOML
/// (`outside`).
pub fn parse_assignment(s: &str) -> Result<Assignment, String> {
    let (key, raw) = s
        .split_once('=')
        .ok_or_else(|| format!("{s}: give KEY=VALUE, e.g. capsules.traction=outside"))?;
    let key = key.trim();
    let valid =
        |p: &str| !p.is_empty() && p.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_');
    if !key.split('.').all(valid) {
        return Err(format!(
            "{s}: `{key}` is not a dotted scene key (e.g. capsules.ca)"
        ));
    }
    let raw = raw.trim();
    let value = match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
        Ok(mut t) => t.remove("v").expect("parsed v"),
        Err(_) if !raw.is_empty() => toml::Value::String(raw.to_string()),
        Err(_) => return Err(format!("{s}: the value is empty")),
    };
    Ok(Assignment {
        key: key.to_string(),
        value,
    })
}

/// The scene of `text` (from `file`) with `sets` applied, parsed and checked for
/// unknown keys. A set that the scene cannot take is blamed on the option. A
/// `capsules.*` key is not applied to a scene without capsules.
pub fn apply(text: &str, file: &Path, sets: &[Assignment]) -> Result<Scene, SceneError> {
    if sets.is_empty() {
        return parse(text, file);
    }
    // the file's own errors first, with its own line numbers
    parse(text, file)?;
    let mut table: toml::Table = toml::from_str(text).expect("a scene that parses is a TOML table");
    let blame = |a: &Assignment, problem: String| SceneError::Override {
        option: format!("--set {a}"),
        file: file.to_path_buf(),
        key: a.key.clone(),
        problem,
    };
    for a in sets {
        // a capsule key means nothing to a scene without capsules (a study's baseline)
        if a.key.starts_with("capsules.") && !table.contains_key("capsules") {
            continue;
        }
        let parts: Vec<&str> = a.key.split('.').collect();
        let (last, path) = parts.split_last().expect("a key has a part");
        let mut t = &mut table;
        for p in path {
            t = t
                .entry(p.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                .as_table_mut()
                .ok_or_else(|| blame(a, format!("`{p}` is a value, not a table")))?;
        }
        t.insert(last.to_string(), a.value.clone());
    }
    let edited = toml::to_string(&table).expect("a TOML table serialises");
    parse(&edited, file).map_err(|e| {
        let problem = match e {
            SceneError::Parse { message, .. } => message,
            other => other.to_string(),
        };
        blame(&sets[0], problem)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const SCENE: &str = "[geometry]\ntype = \"expansion\"\nl = 40\nl_over_d = 5.0\n[flow]\nre = 0.1\n[run]\nuntil = 0.01\n";

    #[test]
    fn values_are_toml_or_bare_strings() {
        let a = parse_assignment("capsules.ca=1e-2").unwrap();
        assert_eq!(
            (a.key.as_str(), a.value.as_float()),
            ("capsules.ca", Some(1e-2))
        );
        let a = parse_assignment("capsules.traction=outside").unwrap();
        assert_eq!(a.value.as_str(), Some("outside"));
        let a = parse_assignment("run.frames_at=[0.0, 5.0]").unwrap();
        assert_eq!(a.value.as_array().map(Vec::len), Some(2));
        for bad in ["capsules.ca", "=3", "a..b=1", "a b=1", "x="] {
            assert!(parse_assignment(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn a_set_changes_the_scene_and_a_bad_one_is_blamed_on_the_option() {
        let f = Path::new("s.toml");
        let s = apply(
            SCENE,
            f,
            &[parse_assignment("geometry.length_over_l=6").unwrap()],
        )
        .unwrap();
        let crate::scene::Geometry::Expansion(e) = &s.geometry else {
            panic!("an expansion")
        };
        assert_eq!(e.length_over_l, 6.0);
        assert_eq!(apply(SCENE, f, &[]).unwrap(), parse(SCENE, f).unwrap());
        // a capsule key leaves a scene without capsules as it is
        let traction = parse_assignment("capsules.traction=outside").unwrap();
        assert_eq!(
            apply(SCENE, f, &[traction]).unwrap(),
            parse(SCENE, f).unwrap()
        );
        for bad in ["geometry.lenght=6", "geometry.l=\"x\"", "geometry.l.x=1"] {
            let e = apply(SCENE, f, &[parse_assignment(bad).unwrap()]).unwrap_err();
            assert!(matches!(e, SceneError::Override { .. }), "{bad}: {e}");
            assert!(e.to_string().contains("--set"), "{e}");
        }
    }
}
