//! Reading a role's TOML config file: every binary takes `--config FILE` over its
//! built-in defaults, and a bad file is refused with the file and the field named.

use serde::de::DeserializeOwned;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum ConfigFileError {
    #[error("cannot read config {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("invalid config {path}: {source}")]
    Parse {
        path: PathBuf,
        source: Box<toml::de::Error>,
    },
}

/// The config in `path`, or the defaults when there is none.
pub fn load<T: DeserializeOwned + Default>(path: Option<&Path>) -> Result<T, ConfigFileError> {
    let Some(path) = path else {
        return Ok(T::default());
    };
    let text = std::fs::read_to_string(path).map_err(|source| ConfigFileError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    toml::from_str(&text).map_err(|e| ConfigFileError::Parse {
        path: path.to_path_buf(),
        source: Box::new(e),
    })
}

/// The config in `path` laid over `base` (a preset): tables merge key by key, any other
/// value in the file replaces the base's. Unknown keys are still refused by name.
pub fn load_over<T: DeserializeOwned + serde::Serialize>(
    base: &T,
    path: Option<&Path>,
) -> Result<T, ConfigFileError> {
    let invalid = |path: &Path, e: toml::de::Error| ConfigFileError::Parse {
        path: path.to_path_buf(),
        source: Box::new(e),
    };
    let base_table = toml::Table::try_from(base).expect("a config serialises to a TOML table");
    let Some(path) = path else {
        return Ok(base_table.try_into().expect("a config round-trips"));
    };
    let text = std::fs::read_to_string(path).map_err(|source| ConfigFileError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let file: toml::Table = toml::from_str(&text).map_err(|e| invalid(path, e))?;
    let mut merged = base_table;
    merge(&mut merged, file);
    merged.try_into().map_err(|e| invalid(path, e))
}

/// Lays `over` onto `base`, recursing into tables present in both.
pub fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::{Deserialize, Serialize};

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Inner {
        a: u32,
        b: Vec<u32>,
    }
    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Outer {
        name: String,
        inner: Inner,
    }

    #[test]
    fn a_file_overrides_only_what_it_names_and_typos_are_refused() {
        let base = Outer {
            name: "preset".into(),
            inner: Inner {
                a: 1,
                b: vec![2, 3],
            },
        };
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("c.toml");
        std::fs::write(&f, "[inner]\nb = [9]\n").unwrap();
        let got: Outer = load_over(&base, Some(&f)).unwrap();
        assert_eq!(got.name, "preset");
        assert_eq!(got.inner, Inner { a: 1, b: vec![9] });
        std::fs::write(&f, "[inner]\nc = 1\n").unwrap();
        let e = load_over(&base, Some(&f)).unwrap_err().to_string();
        assert!(e.contains("c.toml") && e.contains('c'), "{e}");
        assert_eq!(load_over(&base, None).unwrap(), base);
    }
}
