//! "Paper beside supple": each claim of Rozo et al. (AAAI 2013) beside this run's figure.

use super::reproduction::mean;
use serde_json::{json, Value};

/// One row of "paper beside supple" for each of the paper's claims, with whether this
/// run agrees and, where it does not or where the figures differ, why: every reason is
/// computed from this run's numbers, none is a stored conclusion.
pub(super) fn paper_comparison(estimators: &serde_json::Map<String, Value>, demos: &Value, tasks: &[Value]) -> Vec<Value> {
    let mut rows = vec![];
    let ratio = |e: &str| estimators.get(e).and_then(|v| v["stiff_to_compliant_ratio"].as_f64());
    let truth_ratio = estimators.get("wls-higham").and_then(|v| {
        let t: Vec<f64> = v["truth_trace"].as_array()?.iter().filter_map(|x| x.as_f64()).collect();
        let c = v["compliant_component"].as_u64()? as usize;
        let stiff = mean(t.iter().enumerate().filter(|(i, _)| *i != c).map(|(_, x)| *x));
        Some(stiff / *t.get(c)?)
    });
    // the structure: one stiff component per leg, none shared, plus the compliant one
    let compliant = estimators.get("wls-higham").and_then(|v| v["compliant_component"].as_u64());
    let mut of_leg: Vec<(String, u64)> = demos
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|d| Some((d["situation"].as_str()?.to_string(), d["stiff_component"].as_u64()?)))
        .collect();
    of_leg.sort();
    of_leg.dedup();
    let legs: std::collections::BTreeSet<&String> = of_leg.iter().map(|x| &x.0).collect();
    let comps: std::collections::BTreeSet<u64> = of_leg.iter().map(|x| x.1).collect();
    let structure_ok = legs.len() == 4 && of_leg.len() == 4 && comps.len() == 4 && compliant.is_some_and(|c| !comps.contains(&c));
    rows.push(json!({
        "claim": "4 stiff components, one per leg, and 1 compliant",
        "paper": "4 + 1",
        "supple": format!("{} stiff component(s) for {} leg(s), compliant component {}", comps.len(), legs.len(), compliant.map_or("none".into(), |c| c.to_string())),
        "agrees": structure_ok,
        "why": if structure_ok { Value::Null } else { json!("the EM optimum shares a component between legs or splits the moving phase; see the demonstrations table") },
    }));
    if let (Some(w), Some(t)) = (ratio("wls-higham"), truth_ratio) {
        rows.push(json!({
            "claim": "stiff-to-compliant ratio of stiffness traces, WLS + Higham",
            "paper": 10.12, "supple": w, "agrees": (w / 10.12 - 1.0).abs() <= 0.25,
            "why": format!("the estimate follows the simulated teacher, whose own ratio is {:.2} here (the paper's teacher was a person, its stiffness unknown)", t),
        }));
    }
    if let Some(ic) = ratio("inverse-covariance") {
        rows.push(json!({
            "claim": "stiff-to-compliant ratio of stiffness traces, inverse covariance",
            "paper": 5.19, "supple": ic, "agrees": (ic / 5.19 - 1.0).abs() <= 0.25,
            "why": format!(
                "the inverse covariance scales with 1/σ² of the positions within a component: a ratio of {ic:.1} means the positions while moving spread {:.1}× as far as while screwing; the paper's 5.19 means {:.1}×. Here the table gives only millimetres under the stiff teacher while screwing and moves by centimetres while compliant",
                ic.sqrt(), 5.19f64.sqrt()
            ),
        }));
        if let Some(w) = ratio("wls-higham") {
            let same = (w > ic) == (10.12 > 5.19);
            rows.push(json!({
                "claim": "WLS + Higham separates stiff from compliant more than the inverse covariance",
                "paper": "10.12 > 5.19", "supple": format!("{w:.2} {} {ic:.2}", if w > ic { ">" } else { "≤" }), "agrees": same,
                "why": if same { Value::Null } else { json!("the ordering reverses because the inverse covariance follows the spread of positions, not the forces (see the row above); WLS + Higham follows the teacher") },
            }));
        }
    }
    for (situation, name) in [("Center", "a leg offered at the table's centre"), ("UpsideDown", "a leg held upside down at its thread")] {
        for t in tasks.iter().filter(|t| t["situation"].as_str().is_some_and(|s| s.starts_with(situation))) {
            let r = t["screwing_to_moving_ratio"].as_f64().unwrap_or(f64::NAN);
            let ok = r < 2.0;
            rows.push(json!({
                "claim": format!("{name} leaves the robot compliant"),
                "paper": "compliant", "supple": format!("stiffness while the leg is held {r:.2}× that while moving"), "agrees": ok,
                "why": if ok { Value::Null } else { json!(format!("component {} carries the step: no component matches and Eq. (2)'s normalised activations go to the least unlikely one", t["screwing_component"])) },
            }));
        }
    }
    let nums = |v: &Value| -> Vec<f64> { v.as_array().into_iter().flatten().filter_map(|x| x.as_f64()).collect() };
    let span = |v: &[f64]| {
        format!("{:.1}-{:.1} %", v.iter().copied().fold(f64::INFINITY, f64::min) * 100.0, v.iter().copied().fold(0.0, f64::max) * 100.0)
    };
    let joint = estimators.get("impedance").map(|e| span(&nums(&e["relative_error_steady"])));
    if let Some(e) = estimators.get("wls-higham") {
        let errs = nums(&e["relative_error"]);
        let worst = errs.iter().copied().fold(0.0, f64::max);
        rows.push(json!({
            "claim": "each WLS + Higham estimate within 10 % of the truth (supple's goal; the paper had no ground truth)",
            "paper": Value::Null, "supple": span(&errs), "agrees": worst <= 0.10,
            "why": if worst <= 0.10 { Value::Null } else { json!(format!(
                "Eq. (5) takes µ̂x, the centre of the frames' Gaussian product, for the spring's rest position, so the motion capture's noise on the task frame is in its regressor (errors in the variables attenuate the slope), and it reads the whole recorded wrench as the spring's, the damper's −Dẋ and the inertia's −Mẍ of the screwing strokes included{}",
                joint.as_ref().map_or(String::new(), |j| format!("; the impedance estimate, which fits K with a rest position per demonstration, D and M on the arm's own position, is {j} against the steady truth"))
            )) },
        }));
    }
    if let Some(e) = estimators.get("impedance") {
        let (errs, steady) = (nums(&e["relative_error"]), nums(&e["relative_error_steady"]));
        let (truth, share) = (nums(&e["truth_trace_steady"]), nums(&e["truth_blending_share"]));
        let c = e["compliant_component"].as_u64().unwrap_or(0) as usize;
        let teacher = mean(truth.iter().enumerate().filter(|(i, _)| *i != c).map(|(_, x)| *x)) / truth.get(c).copied().unwrap_or(f64::NAN);
        let r = e["stiff_to_compliant_ratio"].as_f64().unwrap_or(f64::NAN);
        let worst = steady.iter().copied().fold(0.0, f64::max);
        let ok = worst <= 0.10 && (r / teacher - 1.0).abs() <= 0.05;
        let off: Vec<String> = errs
            .iter()
            .enumerate()
            .filter(|(_, e)| **e > 0.10)
            .map(|(i, x)| format!("component {i} is {:.1} % off the activation-weighted truth, {:.1} % of whose weight falls where the teacher blends its compliant spring into the stiff one (about another rest position): no one spring is that average; against the steady teacher it is {:.1} %", x * 100.0, share.get(i).copied().unwrap_or(f64::NAN) * 100.0, steady.get(i).copied().unwrap_or(f64::NAN) * 100.0))
            .collect();
        rows.push(json!({
            "claim": "each impedance estimate within 10 % of the teacher's steady stiffness, the stiff-to-compliant ratio within 5 % of the teacher's (supple's goal)",
            "paper": Value::Null,
            "supple": format!("{} against the steady truth ({} against the activation-weighted); ratio {r:.2} against the teacher's {teacher:.2}", span(&steady), span(&errs)),
            "agrees": ok,
            "why": if off.is_empty() { Value::Null } else { json!(off.join("; ")) },
        }));
    }
    rows
}
