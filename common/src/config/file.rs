//! Reading a role's settings: the built-in defaults (or a preset), `--config FILE` over
//! them, the command line over both. A fleet file may extend a base file
//! (`extends = "../local.toml"`, [`load_extending`]). A bad file or flag is refused
//! with the file and the key named.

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
    #[error("invalid command-line setting: {0}")]
    Flags(String),
    #[error("invalid config {path}: {message}")]
    Extends { path: PathBuf, message: String },
}

fn read_text(path: &Path) -> Result<String, ConfigFileError> {
    std::fs::read_to_string(path).map_err(|source| ConfigFileError::Read {
        path: path.to_path_buf(),
        source,
    })
}

fn invalid(path: &Path, e: toml::de::Error) -> ConfigFileError {
    ConfigFileError::Parse {
        path: path.to_path_buf(),
        source: Box::new(e),
    }
}

/// The TOML table in `path`, its read and syntax errors named with the path.
fn read_table(path: &Path) -> Result<toml::Table, ConfigFileError> {
    toml::from_str(&read_text(path)?).map_err(|e| invalid(path, e))
}

/// The config in `path`, or the defaults when there is none.
pub fn load<T: DeserializeOwned + Default>(path: Option<&Path>) -> Result<T, ConfigFileError> {
    let Some(path) = path else {
        return Ok(T::default());
    };
    toml::from_str(&read_text(path)?).map_err(|e| invalid(path, e))
}

/// The config in `path` laid over `base` (a preset): tables merge key by key, any other
/// value in the file replaces the base's. Unknown keys are still refused by name.
pub fn load_over<T: DeserializeOwned + serde::Serialize>(
    base: &T,
    path: Option<&Path>,
) -> Result<T, ConfigFileError> {
    load_layered(base, path, &NoFlags {})
}

/// No command-line layer.
#[derive(serde::Serialize)]
struct NoFlags {}

/// `base`, then the file at `path` over it, then `flags` over both: the three layers of
/// every role's settings. `flags` is a role's clap struct serialised as a table whose
/// keys are dotted config paths (`#[serde(rename = "storage.capacity")]`); unset flags
/// (`None`, an empty list) leave the key alone. Unknown keys are refused by name, the
/// file's with its path.
pub fn load_layered<T: DeserializeOwned + serde::Serialize>(
    base: &T,
    path: Option<&Path>,
    flags: &impl serde::Serialize,
) -> Result<T, ConfigFileError> {
    let mut merged = toml::Table::try_from(base).expect("a config serialises to a TOML table");
    if let Some(path) = path {
        merge(&mut merged, read_table(path)?);
        // Parsed here too, so that the file's own mistakes are reported with its path.
        merged
            .clone()
            .try_into::<T>()
            .map_err(|e| invalid(path, e))?;
    }
    let flags = toml::Table::try_from(flags)
        .map_err(|e| ConfigFileError::Flags(format!("cannot serialise the flags: {e}")))?;
    merge(&mut merged, expand_dotted(flags));
    merged
        .try_into()
        .map_err(|e: toml::de::Error| ConfigFileError::Flags(e.to_string()))
}

/// `{"a.b" = 1}` → `{a = {b = 1}}`.
fn expand_dotted(flat: toml::Table) -> toml::Table {
    let mut out = toml::Table::new();
    for (key, value) in flat {
        let mut parts = key.rsplit('.');
        let leaf = parts
            .next()
            .expect("rsplit yields one part at least")
            .to_string();
        let nested = parts.fold(toml::Table::from_iter([(leaf, value)]), |inner, k| {
            toml::Table::from_iter([(k.to_string(), toml::Value::Table(inner))])
        });
        merge(&mut out, nested);
    }
    out
}

/// Lays `over` onto `base`, recursing into tables present in both. A table whose `kind`
/// changes (a tagged enum such as the sampler) is replaced whole, so that one variant's
/// fields never leak into another.
pub fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o))
                if o.get("kind").is_none_or(|kind| b.get("kind") == Some(kind)) =>
            {
                merge(b, o)
            }
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

/// The deepest chain of `extends` a config may have: a longer one is almost surely a
/// mistake, and a cycle is refused before it gets there.
const MAX_EXTENDS_DEPTH: usize = 16;

/// The TOML table of the file at `path` laid over the files it `extends`: a string (one
/// base) or a list (bases in order, each over the one before), each path relative to
/// the file that names it. Tables merge key by key as in [`merge`]; `extends` itself is
/// removed. A missing base, a cycle or a chain deeper than 16 is refused by name.
pub fn read_extending(path: &Path) -> Result<toml::Table, ConfigFileError> {
    read_chain(path, &mut Vec::new())
}

fn read_chain(path: &Path, seen: &mut Vec<PathBuf>) -> Result<toml::Table, ConfigFileError> {
    let bad = |message: String| ConfigFileError::Extends {
        path: path.to_path_buf(),
        message,
    };
    let mut table = read_table(path)?;
    let Some(extends) = table.remove("extends") else {
        return Ok(table);
    };
    let canonical = path.canonicalize().unwrap_or_else(|_| path.to_path_buf());
    if seen.contains(&canonical) {
        return Err(bad("`extends` comes back to this file (a cycle)".into()));
    }
    if seen.len() >= MAX_EXTENDS_DEPTH {
        return Err(bad(format!(
            "more than {MAX_EXTENDS_DEPTH} files deep in `extends`"
        )));
    }
    let bases: Vec<String> = match extends {
        toml::Value::String(s) => vec![s],
        toml::Value::Array(list) => list
            .into_iter()
            .map(|v| match v {
                toml::Value::String(s) => Ok(s),
                other => Err(bad(format!("`extends` lists {other}, not a path"))),
            })
            .collect::<Result<_, _>>()?,
        other => {
            return Err(bad(format!(
                "`extends` is {other}, not a path or a list of paths"
            )));
        }
    };
    let dir = path.parent().unwrap_or(Path::new(""));
    seen.push(canonical);
    let mut merged = toml::Table::new();
    for base in bases {
        merge(&mut merged, read_chain(&dir.join(base), seen)?);
    }
    seen.pop();
    merge(&mut merged, table);
    Ok(merged)
}

/// The config in the files of `paths`, each laid over the one before, with their
/// `extends` chains resolved ([`read_extending`]); the last file's path names any
/// mistake. Unknown keys are refused by name.
pub fn load_extending<T: DeserializeOwned>(paths: &[PathBuf]) -> Result<T, ConfigFileError> {
    let mut merged = toml::Table::new();
    for p in paths {
        merge(&mut merged, read_extending(p)?);
    }
    let last = paths.last().cloned().unwrap_or_default();
    merged.try_into().map_err(|e| invalid(&last, e))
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

    fn preset() -> Outer {
        Outer {
            name: "preset".into(),
            inner: Inner {
                a: 1,
                b: vec![2, 3],
            },
        }
    }

    #[test]
    fn a_file_overrides_only_what_it_names_and_typos_are_refused() {
        let (base, dir) = (preset(), tempfile::tempdir().unwrap());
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

    #[derive(Debug, PartialEq, Serialize)]
    struct Flags {
        #[serde(rename = "inner.a")]
        a: Option<u32>,
        #[serde(rename = "inner.b", skip_serializing_if = "Vec::is_empty")]
        b: Vec<u32>,
        name: Option<String>,
        #[serde(skip)]
        _not_a_setting: u32,
    }

    #[test]
    fn flags_override_the_file_key_by_key_and_unset_flags_change_nothing() {
        let (base, dir) = (preset(), tempfile::tempdir().unwrap());
        let f = dir.path().join("c.toml");
        std::fs::write(&f, "name = \"file\"\n[inner]\na = 5\n").unwrap();
        let none = Flags {
            a: None,
            b: vec![],
            name: None,
            _not_a_setting: 7,
        };
        let got: Outer = load_layered(&base, Some(&f), &none).unwrap();
        assert_eq!((got.name.as_str(), got.inner.a), ("file", 5));
        assert_eq!(got.inner.b, vec![2, 3]);
        let some = Flags {
            a: Some(9),
            b: vec![4],
            ..none
        };
        let got: Outer = load_layered(&base, Some(&f), &some).unwrap();
        assert_eq!(got.inner, Inner { a: 9, b: vec![4] });
        assert_eq!(got.name, "file");
    }

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    #[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
    enum Tagged {
        Plain,
        Weighted { w: f64 },
    }

    #[test]
    fn a_tagged_table_whose_kind_changes_is_replaced_not_merged() {
        let mut base = toml::Table::try_from(std::collections::BTreeMap::from([(
            "s",
            Tagged::Weighted { w: 0.5 },
        )]))
        .unwrap();
        let over: toml::Table = toml::from_str("[s]\nkind = \"plain\"\n").unwrap();
        merge(&mut base, over);
        let got: std::collections::BTreeMap<String, Tagged> = base.try_into().unwrap();
        assert_eq!(got["s"], Tagged::Plain);
    }

    #[test]
    fn a_file_extends_its_base_and_changes_only_what_it_names() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        std::fs::create_dir(d.join("exp")).unwrap();
        std::fs::write(
            d.join("base.toml"),
            "name = \"base\"\n[inner]\na = 1\nb = [2, 3]\n",
        )
        .unwrap();
        std::fs::write(
            d.join("exp/one.toml"),
            "extends = \"../base.toml\"\n[inner]\na = 7\n",
        )
        .unwrap();
        let got: Outer = load_extending(&[d.join("exp/one.toml")]).unwrap();
        assert_eq!(
            got,
            Outer {
                name: "base".into(),
                inner: Inner {
                    a: 7,
                    b: vec![2, 3]
                }
            }
        );
        // A second file laid over the first, as a repeated --config does.
        std::fs::write(d.join("two.toml"), "name = \"two\"\n").unwrap();
        let got: Outer = load_extending(&[d.join("exp/one.toml"), d.join("two.toml")]).unwrap();
        assert_eq!((got.name.as_str(), got.inner.a), ("two", 7));
        // A list of bases: each over the one before.
        std::fs::write(
            d.join("list.toml"),
            "extends = [\"base.toml\", \"two.toml\"]\n",
        )
        .unwrap();
        let got: Outer = load_extending(&[d.join("list.toml")]).unwrap();
        assert_eq!((got.name.as_str(), got.inner.a), ("two", 1));
    }

    #[test]
    fn a_broken_chain_is_refused_by_name() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        std::fs::write(d.join("a.toml"), "extends = \"b.toml\"\n").unwrap();
        std::fs::write(d.join("b.toml"), "extends = \"a.toml\"\n").unwrap();
        let e = load_extending::<Outer>(&[d.join("a.toml")])
            .unwrap_err()
            .to_string();
        assert!(e.contains("cycle"), "{e}");
        std::fs::write(d.join("c.toml"), "extends = \"missing.toml\"\n").unwrap();
        let e = load_extending::<Outer>(&[d.join("c.toml")])
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing.toml"), "{e}");
        std::fs::write(d.join("n.toml"), "extends = 3\n").unwrap();
        let e = load_extending::<Outer>(&[d.join("n.toml")])
            .unwrap_err()
            .to_string();
        assert!(e.contains("n.toml") && e.contains("not a path"), "{e}");
        std::fs::write(
            d.join("base.toml"),
            "name = \"b\"\n[inner]\na = 1\nb = []\n",
        )
        .unwrap();
        std::fs::write(
            d.join("typo.toml"),
            "extends = \"base.toml\"\n[inner]\nc = 1\n",
        )
        .unwrap();
        let e = load_extending::<Outer>(&[d.join("typo.toml")])
            .unwrap_err()
            .to_string();
        assert!(e.contains("typo.toml") && e.contains('c'), "{e}");
    }
}
