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

/// A crate's modules (`a`, `a::b`) and the modules each one names (`crate::x::…`,
/// `super::y`), from its sources, test modules and comments left out.
fn module_edges(src: &Path) -> std::collections::BTreeMap<String, std::collections::BTreeSet<String>> {
    fn files(dir: &Path, out: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(dir).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                files(&p, out);
            } else if p.extension().is_some_and(|x| x == "rs") {
                out.push(p);
            }
        }
    }
    let mut all = vec![];
    files(src, &mut all);
    let mut modules = std::collections::BTreeMap::new();
    for f in &all {
        let rel = f.strip_prefix(src).unwrap().with_extension("");
        let mut parts: Vec<String> = rel.iter().map(|c| c.to_string_lossy().into_owned()).collect();
        if parts.last().is_some_and(|l| l == "mod") {
            parts.pop();
        }
        if parts == ["lib"] || parts == ["main"] || parts.is_empty() {
            continue;
        }
        modules.insert(parts.join("::"), f.clone());
    }
    let mut edges = std::collections::BTreeMap::new();
    for (name, f) in &modules {
        let text = read(f);
        let text = text.split("#[cfg(test)]\nmod tests").next().unwrap_or_default();
        let code: String = text.lines().map(|l| l.split("//").next().unwrap_or_default()).collect::<Vec<_>>().join("\n");
        let parent = name.rsplit_once("::").map(|(p, _)| p.to_string());
        let mut named = std::collections::BTreeSet::new();
        let mut paths = vec![];
        for (prefix, base) in [("crate::", None), ("super::", parent.as_deref())] {
            for (at, _) in code.match_indices(prefix) {
                let rest: String =
                    code[at + prefix.len()..].chars().take_while(|c| c.is_alphanumeric() || *c == '_' || *c == ':').collect();
                let path = match (prefix, base) {
                    ("crate::", _) => rest,
                    (_, Some(b)) => format!("{b}::{rest}"),
                    _ => continue,
                };
                paths.push(path);
            }
        }
        for path in paths {
            let parts: Vec<&str> = path.split("::").filter(|s| !s.is_empty()).collect();
            // the longest prefix of the path that is a module (not this one, an ancestor or a child)
            if let Some(m) = (1..=parts.len()).rev().map(|n| parts[..n].join("::")).find(|m| modules.contains_key(m)) {
                if &m != name && !name.starts_with(&format!("{m}::")) && !m.starts_with(&format!("{name}::")) {
                    named.insert(m);
                }
            }
        }
        edges.insert(name.clone(), named);
    }
    edges
}

/// A circle of modules, each naming the next, if the edges hold one.
fn circle(edges: &std::collections::BTreeMap<String, std::collections::BTreeSet<String>>) -> Option<Vec<String>> {
    for start in edges.keys() {
        let mut seen = std::collections::BTreeSet::new();
        let mut stack: Vec<(String, Vec<String>)> = vec![(start.clone(), vec![start.clone()])];
        while let Some((m, trail)) = stack.pop() {
            for next in &edges[&m] {
                if next == start {
                    return Some([trail, vec![start.clone()]].concat());
                }
                if seen.insert(next.clone()) {
                    stack.push((next.clone(), [trail.clone(), vec![next.clone()]].concat()));
                }
            }
        }
    }
    None
}

#[test]
fn no_crate_has_an_import_circle_between_its_modules() {
    let mut checked = 0;
    for (path, name) in package_names() {
        let src = root().join(&path).join("src");
        if !src.is_dir() {
            continue;
        }
        let edges = module_edges(&src);
        checked += edges.len();
        assert!(circle(&edges).is_none(), "{name}: the modules {:?} import each other in a circle", circle(&edges).unwrap());
    }
    assert!(checked > 60, "only {checked} modules read");
    // the check sees a circle where there is one: two modules naming each other, through
    // `crate::` and `super::`
    let dir = supple_testing::Scratch::new("house", "circle");
    std::fs::create_dir_all(dir.join("a")).unwrap();
    std::fs::write(dir.join("lib.rs"), "mod a;\nmod b;\n").unwrap();
    std::fs::write(dir.join("a/mod.rs"), "mod c;\n").unwrap();
    std::fs::write(dir.join("a/c.rs"), "use crate::b::Y; // crate::a\n").unwrap();
    std::fs::write(dir.join("b.rs"), "use crate::a::c::X;\n").unwrap();
    let found = circle(&module_edges(&dir));
    std::fs::write(dir.join("b.rs"), "// use crate::a::c::X;\n").unwrap();
    let none = circle(&module_edges(&dir));
    assert!(found.as_ref().is_some_and(|c| c.contains(&"a::c".to_string()) && c.contains(&"b".to_string())), "{found:?}");
    assert!(none.is_none(), "a comment is no import: {none:?}");
}

/// Every built-in plugin's parameters come from one declaration (`#[params]`): no plugin
/// writes a `ParamSpec` list by hand, and each registered plugin's listed defaults are the
/// ones its struct's derive test checks (26 structs, one test each, in their crates).
#[test]
fn no_plugin_lists_its_parameters_by_hand() {
    let mut by_hand = vec![];
    for (path, _) in package_names() {
        let src = root().join(&path).join("src");
        if path == "framework/plugin-api" || path == "framework/derive" || !src.is_dir() {
            continue;
        }
        for (module, file) in module_edges(&src).keys().map(|m| (m.clone(), m.replace("::", "/"))) {
            let candidates = [src.join(format!("{file}.rs")), src.join(&file).join("mod.rs")];
            let Some(f) = candidates.iter().find(|p| p.exists()) else { continue };
            let text = read(f);
            if text.contains("ParamSpec::optional(") || text.contains("ParamSpec::required(") {
                by_hand.push(format!("{path}: {module}"));
            }
        }
    }
    assert!(by_hand.is_empty(), "parameters listed by hand (declare them with #[supple_plugin_api::params]): {by_hand:?}");
    // and every registered plugin lists a doc for each parameter it has
    let r = supple::registry();
    let mut plugins = 0;
    for name in r.names() {
        let info = &r.get(name).expect("listed").info;
        plugins += 1;
        for p in &info.params {
            assert!(!p.doc.is_empty() && !p.ty.is_empty(), "{name}: {p:?}");
        }
    }
    assert!(plugins >= 20, "{plugins} plugins registered");
}
