//! The docs cannot point at nothing: every relative Markdown link, every `docs/…` path
//! named in code, scripts and docs, and every `FILE.md "Section"` reference resolves.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The repository's tracked and untracked-but-not-ignored text files, less vendored code.
fn files() -> Vec<PathBuf> {
    let out = std::process::Command::new("git")
        .args(["ls-files", "--cached", "--others", "--exclude-standard"])
        .current_dir(repo())
        .output()
        .expect("git runs");
    assert!(out.status.success(), "git ls-files failed");
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .filter(|p| !p.contains("third_party/") && !p.contains("/target/"))
        // This file names example references that are not meant to resolve.
        .filter(|p| !p.ends_with("tests/suite/docs.rs"))
        .filter(|p| {
            [
                ".md",
                ".rs",
                ".sh",
                ".toml",
                ".py",
                ".yml",
                ".yaml",
                "Dockerfile",
            ]
            .iter()
            .any(|e| p.ends_with(e))
        })
        .map(PathBuf::from)
        .filter(|p| repo().join(p).is_file())
        .collect()
}

/// GitHub's anchor for a heading: lower case, spaces to hyphens, punctuation dropped.
fn slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
            _ => None,
        })
        .collect()
}

/// The lines of a Markdown text outside code fences.
fn unfenced(md: &str) -> impl Iterator<Item = &str> {
    let mut fenced = false;
    md.lines().filter(move |line| {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            return false;
        }
        !fenced
    })
}

fn headings(md: &str) -> Vec<String> {
    unfenced(md)
        .filter(|line| line.starts_with('#'))
        .map(|line| line.trim_start_matches('#').trim().to_string())
        .collect()
}

/// `](target)` link targets of a Markdown text, outside code fences.
fn links(md: &str) -> Vec<String> {
    let mut out = Vec::new();
    for line in unfenced(md) {
        let mut rest = line;
        while let Some(i) = rest.find("](") {
            rest = &rest[i + 2..];
            if let Some(j) = rest.find(')') {
                out.push(rest[..j].to_string());
                rest = &rest[j..];
            }
        }
    }
    out
}

#[test]
fn every_relative_markdown_link_resolves() {
    let mut broken = Vec::new();
    let mut checked = 0;
    for f in files()
        .iter()
        .filter(|f| f.extension().is_some_and(|e| e == "md"))
    {
        let text = std::fs::read_to_string(repo().join(f)).unwrap();
        let dir = f.parent().unwrap_or(Path::new(""));
        for link in links(&text) {
            let link = link.split_whitespace().next().unwrap_or("").to_string();
            if link.is_empty() || link.contains("://") || link.starts_with("mailto:") {
                continue;
            }
            let (path, anchor) = link.split_once('#').unwrap_or((&link, ""));
            let target = if path.is_empty() {
                f.clone()
            } else {
                dir.join(path)
            };
            checked += 1;
            let full = repo().join(&target);
            if !full.exists() {
                broken.push(format!("{}: {link} (no {})", f.display(), target.display()));
            } else if !anchor.is_empty() && full.is_file() {
                let md = std::fs::read_to_string(&full).unwrap_or_default();
                if !headings(&md).iter().any(|h| slug(h) == anchor) {
                    broken.push(format!("{}: {link} (no heading #{anchor})", f.display()));
                }
            }
        }
    }
    assert!(
        checked > 50,
        "only {checked} links found: is the scan broken?"
    );
    assert!(broken.is_empty(), "broken links:\n{}", broken.join("\n"));
}

/// Paths into the repository (`docs/…`, `common/…`, `deploy/…`, …) named anywhere: in
/// code comments, scripts, configs and docs. The experiment log is history and names
/// files as they were then, so it is not held to today's tree.
#[test]
fn every_repository_path_named_exists() {
    const ROOTS: [&str; 7] = [
        "docs/",
        "common/",
        "actor/",
        "learner/",
        "replay/",
        "deploy/",
        "dashboards/",
    ];
    let mut broken = BTreeSet::new();
    let mut checked = 0;
    for f in files() {
        if f.starts_with("docs/experiments") {
            continue;
        }
        let text = std::fs::read_to_string(repo().join(&f)).unwrap();
        for root in ROOTS {
            let mut rest = text.as_str();
            while let Some(i) = rest.find(root) {
                let before = rest[..i].chars().next_back();
                let tail = &rest[i..];
                rest = &rest[i + root.len()..];
                // `../docs/x`, `foo_docs/` or `runs/deploy/` are another path or a word.
                if before.is_some_and(|c| c.is_alphanumeric() || "_./-".contains(c)) {
                    continue;
                }
                let end = tail
                    .find(|c: char| !(c.is_alphanumeric() || "-_./".contains(c)))
                    .unwrap_or(tail.len());
                let path = tail[..end].trim_end_matches(['.', '/']);
                // Placeholders (NAME, ROLE, FILE) and globs are not paths.
                if path.len() <= root.len()
                    || path.chars().any(|c| c.is_ascii_uppercase())
                    || tail[end..].starts_with(['*', '{', '<', '$'])
                {
                    continue;
                }
                checked += 1;
                if !repo().join(path).exists() {
                    broken.insert(format!("{}: {path}", f.display()));
                }
            }
        }
    }
    assert!(
        checked > 200,
        "only {checked} paths found: is the scan broken?"
    );
    assert!(
        broken.is_empty(),
        "paths that do not exist:\n{}",
        broken.into_iter().collect::<Vec<_>>().join("\n")
    );
}

/// `README "Section"` and `docs/FILE.md "Section"`: the file has a heading, or a
/// paragraph that opens in bold (a run-in heading), that contains the quoted words.
#[test]
fn every_named_section_exists() {
    let mut broken = BTreeSet::new();
    let mut checked = 0;
    for f in files() {
        let text = std::fs::read_to_string(repo().join(&f)).unwrap();
        // Comments wrap: join lines, dropping comment markers, so a reference split
        // over two lines is read whole.
        let joined: String = text
            .lines()
            .map(|l| {
                l.trim()
                    .trim_start_matches("///")
                    .trim_start_matches("//!")
                    .trim_start_matches("//")
                    .trim_start_matches('#')
                    .trim()
            })
            .collect::<Vec<_>>()
            .join(" ");
        for (i, _) in joined.match_indices(" \"") {
            let head = &joined[..i];
            let file = if head.ends_with("README") || head.ends_with("README,") {
                "README.md".to_string()
            } else if let Some(p) = head
                .rsplit(|c: char| c.is_whitespace() || c == '(' || c == '`')
                .next()
                && p.trim_end_matches([',', '`']).ends_with(".md")
                && p.contains("docs/")
            {
                p.trim_end_matches([',', '`']).to_string()
            } else {
                continue;
            };
            let tail = &joined[i + 2..];
            let Some(end) = tail.find('"') else { continue };
            let section = &tail[..end];
            if section.len() < 3 || section.len() > 80 {
                continue;
            }
            checked += 1;
            let md = std::fs::read_to_string(repo().join(&file)).unwrap_or_default();
            let run_in = md
                .lines()
                .filter_map(|l| l.strip_prefix("**"))
                .any(|l| l.split("**").next().is_some_and(|h| h.contains(section)));
            if !run_in && !headings(&md).iter().any(|h| h.contains(section)) {
                broken.insert(format!("{}: {file} \"{section}\"", f.display()));
            }
        }
    }
    assert!(
        checked > 5,
        "only {checked} section references found: is the scan broken?"
    );
    assert!(
        broken.is_empty(),
        "references to sections that do not exist:\n{}",
        broken.into_iter().collect::<Vec<_>>().join("\n")
    );
}

#[test]
fn the_readme_is_a_front_door() {
    let readme = std::fs::read_to_string(repo().join("README.md")).unwrap();
    let lines = readme.lines().count();
    assert!(
        lines <= 300,
        "README.md has {lines} lines, more than 300: move the rest to docs/"
    );
    for command in ["deploy/run.sh", "deploy/test.sh"] {
        assert!(readme.contains(command), "README.md lost {command}");
    }
}

#[test]
fn the_link_scanners_see_what_they_should() {
    assert_eq!(
        slug("Where every method breaks: a real robot's conditions (issue 13)"),
        "where-every-method-breaks-a-real-robots-conditions-issue-13"
    );
    assert_eq!(links("a [b](c.md#d) and [e](f/) ```x```"), ["c.md#d", "f/"]);
    assert_eq!(headings("# A\n```\n# not\n```\n## B"), ["A", "B"]);
}

/// Every binary's help (and each subcommand's) says what a flag does, not its history:
/// no dates, issue numbers or README sections.
#[test]
fn no_help_text_carries_history() {
    let dir = crate::netns::bin_dir();
    let commands: [(&str, &[&str]); 8] = [
        (
            "deadend-eval",
            &["run", "sweep", "watch", "select", "rank", "merge", "tables"],
        ),
        (
            "deadend-learner",
            &["train", "pendulum", "probe", "export-policy"],
        ),
        (
            "deadend-world",
            &["generate", "benchmark", "verify", "render"],
        ),
        (
            "deadend-fleet",
            &["run", "print-config", "render-pod-roles"],
        ),
        ("deadend-actor", &[]),
        ("deadend-replay", &[]),
        ("deadend-router", &[]),
        ("deadend-coordinator", &[]),
    ];
    let mut read = 0;
    for (bin, subs) in commands {
        let mut runs: Vec<Vec<&str>> = vec![vec!["--help"]];
        runs.extend(subs.iter().map(|s| vec![*s, "--help"]));
        for args in runs {
            let out = std::process::Command::new(dir.join(bin))
                .args(&args)
                .output()
                .unwrap_or_else(|e| panic!("{bin}: {e}"));
            assert!(out.status.success(), "{bin} {args:?} failed");
            let help = String::from_utf8_lossy(&out.stdout);
            for word in ["2026", "README", "issue "] {
                assert!(
                    !help.contains(word),
                    "{bin} {args:?}: help mentions {word:?}:\n{help}"
                );
            }
            read += 1;
        }
    }
    assert!(read >= 23);
}
