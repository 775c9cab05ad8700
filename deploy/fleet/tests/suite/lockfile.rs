//! The build uses the vendored, patched `zenoh-link-tls` (upstream zenoh #2557), not the
//! registry's racy one. After a `cargo update` to a zenoh whose version the patch no
//! longer matches, cargo only warns "patch was not used" and builds the registry crate;
//! this test fails instead.

use std::path::Path;

/// Each `[[package]]` of a Cargo.lock as its lines.
fn packages(lock: &str) -> Vec<Vec<&str>> {
    lock.split("[[package]]")
        .skip(1)
        .map(|p| p.lines().map(str::trim).filter(|l| !l.is_empty()).collect())
        .collect()
}

fn field<'a>(package: &[&'a str], key: &str) -> Option<&'a str> {
    package.iter().find_map(|l| {
        l.strip_prefix(key)
            .and_then(|r| r.trim_start().strip_prefix('='))
            .map(|v| v.trim().trim_matches('"'))
    })
}

#[test]
fn the_patched_zenoh_link_tls_is_the_one_in_the_build() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let lock = std::fs::read_to_string(root.join("Cargo.lock")).unwrap();
    let tls: Vec<Vec<&str>> = packages(&lock)
        .into_iter()
        .filter(|p| field(p, "name") == Some("zenoh-link-tls"))
        .collect();
    assert_eq!(
        tls.len(),
        1,
        "one zenoh-link-tls in Cargo.lock, the patched one: {tls:?}"
    );
    // A path dependency has no `source` in the lock file; the registry's has one.
    assert_eq!(
        field(&tls[0], "source"),
        None,
        "Cargo.lock builds zenoh-link-tls from {:?}, not the vendored patch in \
         common/third_party/zenoh-link-tls: after a zenoh update, bring the patch to the \
         new version (common/third_party/zenoh-link-tls/README.md)",
        field(&tls[0], "source")
    );
    let vendored =
        std::fs::read_to_string(root.join("common/third_party/zenoh-link-tls/Cargo.toml")).unwrap();
    let version = vendored
        .lines()
        .find_map(|l| l.strip_prefix("version = "))
        .map(|v| v.trim_matches('"'))
        .unwrap();
    assert_eq!(field(&tls[0], "version"), Some(version));
    // And the patch table still names it.
    let manifest = std::fs::read_to_string(root.join("Cargo.toml")).unwrap();
    let patch = manifest.split("[patch.crates-io]").nth(1).unwrap_or("");
    assert!(
        patch.contains("zenoh-link-tls = { path = \"common/third_party/zenoh-link-tls\" }"),
        "Cargo.toml's [patch.crates-io] no longer names the vendored zenoh-link-tls"
    );
    // The patch matches the zenoh the build uses, version for version.
    let zenoh = packages(&lock)
        .into_iter()
        .find(|p| field(p, "name") == Some("zenoh"))
        .unwrap();
    assert_eq!(field(&zenoh, "version"), Some(version));
}
