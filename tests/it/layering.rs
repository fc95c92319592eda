//! The house's layering, checked on the source: the core crate depends on no HTTP, chart or
//! eval crate, and no two files of a crate import each other (a file circle: each would need
//! the other to be read first). Imports are read from `crate::…` and `super::…` paths outside
//! `#[cfg(test)]` modules and comments; a path names the longest module file it begins with.
//! `RELIGHT_LAYERING_SRC=DIR` checks another source folder instead (an older checkout's
//! `src/`, say).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use crate::support::repo_path;

/// Every `.rs` file under `dir`, by module path (`bake::tracer`; `mod.rs` and `lib.rs` name
/// their directory's module).
fn module_files(dir: &Path) -> BTreeMap<Vec<String>, PathBuf> {
    let mut files = BTreeMap::new();
    let mut pending = vec![dir.to_path_buf()];
    while let Some(folder) = pending.pop() {
        for entry in std::fs::read_dir(&folder).expect("a source folder") {
            let path = entry.expect("an entry").path();
            if path.is_dir() {
                pending.push(path);
            } else if path.extension().is_some_and(|e| e == "rs") {
                let relative = path.strip_prefix(dir).expect("under the folder");
                let mut module: Vec<String> = relative
                    .with_extension("")
                    .iter()
                    .map(|part| part.to_string_lossy().into_owned())
                    .collect();
                if matches!(module.last().map(String::as_str), Some("mod" | "lib")) {
                    module.pop();
                }
                files.insert(module, path);
            }
        }
    }
    files
}

/// The source without `//` comments and without anything from the first `#[cfg(test)]` on
/// (test modules sit at the end of a file).
fn code_of(path: &Path) -> String {
    let text = std::fs::read_to_string(path).expect("a source file");
    let text = text.split("#[cfg(test)]").next().unwrap_or_default();
    text.lines()
        .map(|line| line.split("//").next().unwrap_or_default())
        .collect::<Vec<_>>()
        .join("\n")
}

/// Module paths a file refers to: `crate::a::b…`, `super::a…` and the names inside a
/// `use crate::a::{b, c}` group, each as written (not yet resolved to a file).
fn referred_paths(code: &str, own: &[String]) -> Vec<Vec<String>> {
    // `super` names the parent module, from `a/mod.rs` and from `a.rs` alike.
    let parent = own[..own.len().saturating_sub(1)].to_vec();
    let words: Vec<&str> = code
        .split(|c: char| !(c.is_alphanumeric() || c == '_' || c == ':' || c == '{' || c == ','))
        .filter(|w| w.starts_with("crate::") || w.starts_with("super::"))
        .collect();
    let mut paths = Vec::new();
    for word in words {
        let (base, rest) = match word.strip_prefix("crate::") {
            Some(rest) => (Vec::new(), rest),
            None => (parent.clone(), word.trim_start_matches("super::")),
        };
        let (stem, group) = match rest.split_once("::{") {
            Some((stem, group)) => (stem, Some(group)),
            None => (rest.trim_end_matches("::").trim_end_matches('{'), None),
        };
        let mut path = base;
        path.extend(
            stem.split("::")
                .filter(|p| !p.is_empty() && !p.contains(['{', ',']))
                .map(String::from),
        );
        if let Some(group) = group {
            for item in group.split(',') {
                let item = item.trim().split("::").next().unwrap_or_default();
                if item.starts_with(|c: char| c.is_ascii_lowercase()) {
                    let mut with_item = path.clone();
                    with_item.push(item.to_string());
                    paths.push(with_item);
                }
            }
        }
        paths.push(path);
    }
    paths
}

/// The pairs of files of the crate at `src` that import each other.
fn file_circles(src: &Path) -> Vec<String> {
    let files = module_files(src);
    let resolve = |path: &[String]| {
        (1..=path.len())
            .rev()
            .map(|k| path[..k].to_vec())
            .find(|prefix| files.contains_key(prefix))
    };
    let mut imports: BTreeSet<(Vec<String>, Vec<String>)> = BTreeSet::new();
    for (module, path) in &files {
        for referred in referred_paths(&code_of(path), module) {
            if let Some(target) = resolve(&referred) {
                // A module may use its own parents' and children's items freely.
                if target != *module && !module.starts_with(&target) && !target.starts_with(module)
                {
                    imports.insert((module.clone(), target));
                }
            }
        }
    }
    imports
        .iter()
        .filter(|(a, b)| a < b && imports.contains(&(b.clone(), a.clone())))
        .map(|(a, b)| format!("{} <-> {}", a.join("::"), b.join("::")))
        .collect()
}

#[test]
fn no_two_files_of_a_crate_import_each_other() {
    for krate in ["crates/core", "crates/server", "crates/eval"] {
        let src = std::env::var_os("RELIGHT_LAYERING_SRC")
            .map(PathBuf::from)
            .unwrap_or_else(|| repo_path(krate).join("src"));
        let circles = file_circles(&src);
        assert!(circles.is_empty(), "{krate}: {}", circles.join(", "));
    }
}

#[test]
fn the_circle_check_sees_a_circle() {
    let dir = crate::support::temp_dir();
    let src = dir.path();
    std::fs::write(src.join("lib.rs"), "pub mod a;\npub mod b;\n").expect("write");
    std::fs::write(
        src.join("a.rs"),
        "use super::b::Thing;\npub struct Other;\n",
    )
    .expect("write");
    std::fs::write(
        src.join("b.rs"),
        "pub struct Thing;\nfn f(_: crate::a::Other) {}\n",
    )
    .expect("write");
    assert_eq!(file_circles(src), vec!["a <-> b".to_string()]);
    std::fs::write(src.join("b.rs"), "pub struct Thing;\n").expect("write");
    assert!(file_circles(src).is_empty());
}

#[test]
fn the_core_depends_on_no_http_chart_or_eval_crate() {
    let manifest = std::fs::read_to_string(repo_path("crates/core/Cargo.toml")).expect("manifest");
    let dependencies: Vec<&str> = manifest
        .lines()
        .skip_while(|line| line.trim() != "[dependencies]")
        .skip(1)
        .take_while(|line| !line.starts_with('['))
        .filter_map(|line| line.split(['.', '=', ' ']).next())
        .filter(|name| !name.is_empty() && !name.starts_with('#'))
        .collect();
    assert!(dependencies.contains(&"obvhs"), "{dependencies:?}");
    for forbidden in [
        "axum",
        "hyper",
        "tower",
        "tower-http",
        "plotters",
        "relight-server",
        "relight-eval",
    ] {
        assert!(
            !dependencies.contains(&forbidden),
            "relight-core depends on {forbidden}"
        );
    }
}
