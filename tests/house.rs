//! The house's rules, checked on the manifests and ARCHITECTURE.md: every workspace member
//! is named there, nothing under `framework/` depends on a plugin, only `supple-recording`
//! reads MCAP with the `mcap` crate outside tests.

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).to_path_buf()
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The workspace's members, as the root manifest lists them.
fn members() -> Vec<String> {
    let text = read(&root().join("Cargo.toml"));
    let start = text.find("members = [").expect("a members list");
    let list = &text[start..start + text[start..].find(']').expect("the list's end")];
    list.lines().filter_map(|l| l.trim().strip_prefix('"')?.strip_suffix("\",").map(str::to_string)).collect()
}

/// The names in a manifest's `[dependencies]` (and its target-specific ones), not its
/// dev- or build-dependencies.
fn dependencies(manifest: &str) -> Vec<String> {
    let mut out = vec![];
    let mut inside = false;
    for l in manifest.lines().map(str::trim) {
        if l.starts_with('[') {
            inside = l == "[dependencies]" || (l.starts_with("[target.") && l.ends_with(".dependencies]"));
            continue;
        }
        if inside {
            if let Some((name, _)) = l.split_once('=') {
                let name = name.trim().trim_end_matches(".workspace").trim();
                if !name.is_empty() && !name.starts_with('#') {
                    out.push(name.to_string());
                }
            }
        }
    }
    out
}

/// The package name of each workspace member (the root's is `supple`).
fn package_names() -> Vec<(String, String)> {
    members()
        .into_iter()
        .map(|m| {
            let text = read(&root().join(&m).join("Cargo.toml"));
            let name = text
                .lines()
                .find_map(|l| l.trim().strip_prefix("name = \"")?.strip_suffix('"').map(str::to_string))
                .unwrap_or_else(|| panic!("{m}: no package name"));
            (m, name)
        })
        .collect()
}

#[test]
fn every_workspace_member_is_named_in_architecture_md() {
    let arch = read(&root().join("ARCHITECTURE.md"));
    let members = members();
    assert!(members.len() > 10, "the members list was read: {members:?}");
    for (path, name) in package_names() {
        if path == "." {
            continue;
        }
        if let Some(example) = path.strip_prefix("plugins/examples/") {
            // the examples share a row: `plugins/examples`, each by its short name
            assert!(arch.contains("`plugins/examples`") && arch.contains(example), "the example {example} is not in ARCHITECTURE.md");
            continue;
        }
        assert!(arch.contains(&format!("`{path}`")), "{path} is not in ARCHITECTURE.md's table");
        assert!(arch.contains(&format!("`{name}`")), "{name} ({path}) is not named in ARCHITECTURE.md");
    }
}

#[test]
fn no_framework_crate_depends_on_a_plugin_and_only_recording_uses_mcap() {
    let names = package_names();
    let plugins: Vec<&str> = names.iter().filter(|(p, _)| p.starts_with("plugins/")).map(|(_, n)| n.as_str()).collect();
    assert!(plugins.contains(&"supple-tpgmm"), "{plugins:?}");
    for (path, name) in &names {
        let deps = dependencies(&read(&root().join(path).join("Cargo.toml")));
        if path.starts_with("framework/") {
            let up: Vec<&String> = deps.iter().filter(|d| plugins.contains(&d.as_str())).collect();
            assert!(up.is_empty(), "{name} ({path}) depends on the plugins {up:?}");
        }
        if name != "supple-recording" {
            assert!(!deps.iter().any(|d| d == "mcap"), "{name} depends on mcap: read recordings through supple-recording");
        }
    }
    // the check reads what it should: the command does depend on plugins
    let root_deps = dependencies(&read(&root().join("Cargo.toml")));
    assert!(root_deps.iter().any(|d| d == "supple-tpgmm") && !root_deps.iter().any(|d| d == "hiroz-protocol"), "{root_deps:?}");
}
