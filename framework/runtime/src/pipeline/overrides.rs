//! `--set node.param=value` overrides (and `--set clock=...`, the whole clock): parsed
//! from the command line and spliced into the pipeline's text before it is read, so that
//! every diagnostic points into the text as changed (and the file says `(with --set)`).

use crate::diag::{Diagnostic, Diagnostics, SourceFile};
use crate::sron::{SKind, SValue, Span};

/// A `--set target=value` override: `node.param`, `clock.field`, or `clock` (the whole
/// clock, say `Wall(rate_hz: 1000, duration_s: None)` to run a sim pipeline in real time).
#[derive(Clone, Debug, PartialEq)]
pub struct Override {
    /// Node name (or `clock`).
    pub target: String,
    /// Parameter (or clock field) name; empty for the whole clock.
    pub field: String,
    /// The new value, RON text.
    pub value: String,
}

impl Override {
    /// Parses `node.param=value`.
    pub fn parse(s: &str) -> Result<Override, String> {
        let (lhs, value) = s.split_once('=').ok_or_else(|| format!("--set {s}: expected node.param=value"))?;
        if lhs.trim() == "clock" {
            ron::from_str::<ron::Value>(value.trim()).map_err(|e| format!("--set {s}: the value `{value}` is not RON ({})", e.code))?;
            return Ok(Override { target: "clock".into(), field: String::new(), value: value.trim().into() });
        }
        let (target, field) =
            lhs.trim().rsplit_once('.').ok_or_else(|| format!("--set {s}: expected node.param=value, found no `.` in `{lhs}`"))?;
        if target.is_empty() || field.is_empty() {
            return Err(format!("--set {s}: expected node.param=value"));
        }
        ron::from_str::<ron::Value>(value.trim()).map_err(|e| format!("--set {s}: the value `{value}` is not RON ({})", e.code))?;
        Ok(Override { target: target.trim().into(), field: field.trim().into(), value: value.trim().into() })
    }
}

pub(super) fn apply_overrides(src: &SourceFile, root: &SValue, overrides: &[Override]) -> Result<String, Diagnostics> {
    // Splices from the end of the file backwards so earlier spans stay valid.
    let mut edits: Vec<(Span, String)> = Vec::new();
    let mut errs = Vec::new();
    // the `params` added to nodes that had none: where, and the fields
    let mut new_params: Vec<(usize, Vec<(String, String)>)> = Vec::new();
    for o in overrides {
        if o.target == "clock" && o.field.is_empty() {
            match root.field("clock") {
                Some((_, _, v)) => edits.push((v.span.clone(), o.value.clone())),
                None => errs
                    .push(Diagnostic::plain("--set clock", format!("{} has no `clock` to replace", src.name)).expected("a pipeline file")),
            }
            continue;
        }
        let container: Option<(&SValue, bool)> = if o.target == "clock" {
            root.field("clock").map(|f| (&f.2, false))
        } else {
            node_entries(root).into_iter().find(|(n, _, _)| *n == o.target).map(|(_, _, v)| (v, true))
        };
        let Some((value, is_node)) = container else {
            let names: Vec<String> = node_entries(root).iter().map(|(n, _, _)| format!("`{n}`")).collect();
            errs.push(
                Diagnostic::plain(format!("--set {}.{}", o.target, o.field), format!("no node `{}` in {}", o.target, src.name))
                    .expected(format!("`clock` or one of the nodes {}", names.join(", "))),
            );
            continue;
        };
        let target = if is_node {
            match value.field("params") {
                Some((_, _, p)) => p,
                None => {
                    // no params yet: add them after the node's opening parenthesis
                    // (every override of such a node in the one `params` added, the last
                    // value of a field given twice kept)
                    let open = src.text[value.span.clone()].find('(').map(|k| value.span.start + k + 1);
                    if let Some(at) = open {
                        match new_params.iter_mut().find(|(a, _)| *a == at) {
                            Some((_, fields)) => {
                                fields.retain(|(f, _)| *f != o.field);
                                fields.push((o.field.clone(), o.value.clone()));
                            }
                            None => new_params.push((at, vec![(o.field.clone(), o.value.clone())])),
                        }
                    }
                    continue;
                }
            }
        } else {
            value
        };
        match target.field(&o.field) {
            Some((_, _, v)) => edits.push((v.span.clone(), o.value.clone())),
            None => {
                let open = src.text[target.span.clone()].find('(').map(|k| target.span.start + k + 1);
                match open {
                    Some(at) => edits.push((at..at, format!("{}: {}, ", o.field, o.value))),
                    None => errs.push(
                        Diagnostic::new(src, target.span.clone(), format!("--set {}.{}: cannot add a field here", o.target, o.field))
                            .expected("a struct `( ... )`"),
                    ),
                }
            }
        }
    }
    if !errs.is_empty() {
        return Err(Diagnostics(errs));
    }
    for (at, fields) in new_params {
        let inner: Vec<String> = fields.iter().map(|(f, v)| format!("{f}: {v}")).collect();
        edits.push((at..at, format!("params: ({}), ", inner.join(", "))));
    }
    edits.sort_by_key(|e| std::cmp::Reverse(e.0.start));
    let mut text = src.text.to_string();
    for (span, new) in edits {
        text.replace_range(span, &new);
    }
    Ok(text)
}

fn node_entries(root: &SValue) -> Vec<(&str, Span, &SValue)> {
    match root.field("nodes").map(|f| &f.2.kind) {
        Some(SKind::Map(entries)) => entries.iter().filter_map(|(k, v)| k.as_str().map(|n| (n, k.span.clone(), v))).collect(),
        _ => vec![],
    }
}
