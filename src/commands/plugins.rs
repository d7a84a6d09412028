//! `supple plugins`: every plugin the registry knows (built in and `--load`ed), with its
//! role, ports, parameters and origin; and the built-in ones this build leaves out.

use super::EXIT_OK;
use std::path::PathBuf;

pub(super) fn cmd_plugins(load: &[PathBuf], json: bool) -> i32 {
    let mut r = crate::registry();
    if let Err(code) = super::load_libraries(&mut r, load) {
        return code;
    }
    let mut rows = vec![];
    for e in r.entries() {
        let ports = if e.info.role.makes_nodes() {
            // ports may depend on parameters: show them for the defaults where they parse
            let defaults: Vec<String> =
                e.info.params.iter().filter_map(|p| p.default.as_ref().map(|d| format!("{}: {d}", p.name))).collect();
            e.plugin.ports(&supple_plugin_api::Params::from_ron(format!("({})", defaults.join(", ")))).ok()
        } else {
            None
        };
        rows.push((e, ports));
    }
    if json {
        let v: Vec<serde_json::Value> = rows
            .iter()
            .map(|(e, ports)| {
                serde_json::json!({
                    "name": e.info.name, "role": e.info.role.name(), "doc": e.info.doc,
                    "origin": e.origin.to_string(), "params": e.info.params, "ports": ports,
                })
            })
            .collect();
        println!("{}", serde_json::to_string_pretty(&v).unwrap_or_default());
        return EXIT_OK;
    }
    for (e, ports) in rows {
        println!("{}  [{}]  {}", e.info.name, e.info.role, e.info.doc);
        println!("    origin: {}", e.origin);
        match ports {
            Some(p) => {
                for i in &p.inputs {
                    println!("    in   {:<12} {}{}", i.name, i.ty, if i.optional { " (optional)" } else { "" });
                }
                for o in &p.outputs {
                    println!("    out  {:<12} {}", o.name, o.ty);
                }
            }
            None if e.info.role.makes_nodes() => println!("    ports depend on the parameters"),
            None => {}
        }
        for p in &e.info.params {
            let d = p.default.as_ref().map(|d| format!(" = {d}")).unwrap_or_else(|| " (required)".into());
            println!("    param {}: {}{}  — {}", p.name, p.ty, d, p.doc);
        }
    }
    for (name, how) in r.left_out_all() {
        println!("{name}  not in this build: {how}");
    }
    EXIT_OK
}
