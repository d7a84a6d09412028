//! Every validation error, each from a bad file: line, column, the underlined text and
//! the message and expectation.

mod common;
use common::*;
use supple_runtime::Diagnostic;

fn one(name: &str) -> (Diagnostic, String) {
    let path = bad(name);
    let text = std::fs::read_to_string(&path).unwrap();
    let errs = match plan_file(&path) {
        Ok(_) => panic!("{name} should not validate"),
        Err(e) => e.0,
    };
    assert_eq!(errs.len(), 1, "{name}: expected one error, got {errs:#?}");
    let d = errs.into_iter().next().unwrap();
    let under = text[d.span.clone()].to_string();
    (d, under)
}

fn check(d: &Diagnostic, under: &str, line: usize, col: usize, text: &str, msg: &str, expected: &str) {
    assert_eq!((d.line, d.column), (line, col), "position of {d}");
    assert_eq!(under, text, "underlined text of {d}");
    assert!(d.message.contains(msg), "message `{}` should contain `{msg}`", d.message);
    let e = d.expected.as_deref().unwrap_or("");
    assert!(e.contains(expected), "expected `{e}` should contain `{expected}`");
    assert!(d.file.ends_with(".ron"), "{}", d.file);
}

#[test]
fn unknown_plugin() {
    let (d, u) = one("unknown_plugin.ron");
    check(&d, &u, 5, 25, "\"sigmal\"", "unknown plugin `sigmal`", "`signal`");
}

#[test]
fn a_plugin_this_build_left_out_says_how_to_get_it() {
    let text = std::fs::read_to_string(bad("unknown_plugin.ron")).unwrap();
    let mut r = registry();
    r.not_built("sigmal", "a build with the `signals` feature");
    let p = supple_runtime::pipeline::parse_str("left_out.ron", &text, ".".into(), &[]).unwrap();
    let d = supple_runtime::plan(p, &mut r).err().expect("not valid").0.remove(0);
    assert_eq!((d.line, d.column), (5, 25), "{d}");
    assert_eq!(d.message, "plugin `sigmal` is not in this build");
    assert_eq!(d.expected.as_deref(), Some("a build with the `signals` feature"));
    assert_eq!(r.left_out_all().collect::<Vec<_>>(), [("sigmal", "a build with the `signals` feature")]);
    // a plugin that is registered is not left out, whatever was marked
    r.not_built("signal", "never shown");
    assert_eq!(r.left_out("signal"), None);
    assert!(r.left_out_all().all(|(n, _)| n != "signal"));
}

#[test]
fn unknown_port() {
    let (d, u) = one("unknown_port.ron");
    check(&d, &u, 8, 18, "wrench", "node `gen` (plugin `signal`) has no output port `wrench`", "`out` (WrenchStamped)");
}

#[test]
fn type_mismatch() {
    let (d, u) = one("type_mismatch.ron");
    check(
        &d,
        &u,
        8,
        13,
        "\"gen.out -> print.in\"",
        "type mismatch: `gen.out` carries PoseStamped, `print.in` takes WrenchStamped",
        "an output of type WrenchStamped",
    );
}

#[test]
fn unconnected_input() {
    let (d, u) = one("unconnected_input.ron");
    check(&d, &u, 6, 9, "\"print\"", "input `print.in` (WrenchStamped) is not connected", "-> print.in");
}

#[test]
fn rate_that_does_not_divide_the_clock() {
    let (d, u) = one("bad_rate.ron");
    check(&d, &u, 5, 44, "300", "rate 300 Hz does not divide the clock rate 1000 Hz", "a whole divisor of 1000");
}

#[test]
fn unknown_clock() {
    let (d, u) = one("unknown_clock.ron");
    check(
        &d,
        &u,
        3,
        12,
        "Real(rate_hz: 1000, duration_s: 1.0)",
        "unknown clock",
        "`Sim(rate_hz: ..., duration_s: ..., seed: ...)` or `Wall(",
    );
}

#[test]
fn a_field_the_clock_has_not() {
    let (d, u) = one("clock_field.ron");
    check(&d, &u, 3, 32, "seed", "unknown field `seed` in the `Wall` clock", "`rate_hz`, `duration_s`");
}

#[test]
fn unknown_parameter() {
    let (d, u) = one("unknown_param.ron");
    check(&d, &u, 5, 92, "frequncy_hz", "unknown parameter `frequncy_hz` for plugin `signal`", "`frequency_hz` (f64)");
}

#[test]
fn missing_parameter() {
    let (d, u) = one("missing_param.ron");
    check(&d, &u, 5, 43, "(shape: Sine)", "node `gen` is missing parameter `amplitude`", "`amplitude: <[f64; 6]>`");
}

#[test]
fn cycle_without_delay() {
    let (d, u) = one("cycle.ron");
    check(&d, &u, 9, 9, "\"a.out -> b.in\"", "these links form a cycle without a delay", "a delayed link `~>`");
    assert_eq!(d.related.len(), 1, "the other link of the cycle is pointed at");
    let text = std::fs::read_to_string(bad("cycle.ron")).unwrap();
    assert_eq!(&text[d.related[0].0.clone()], "\"b.out -> a.in\"");
}

#[test]
fn a_delayed_link_breaks_the_cycle() {
    let text = std::fs::read_to_string(bad("cycle.ron")).unwrap().replace("b.out -> a.in", "b.out ~> a.in");
    plan_text("cycle-delayed.ron", &text).expect("a delayed cycle validates");
}

#[test]
fn parameter_of_the_wrong_type() {
    let (d, u) = one("param_type.ron");
    assert_eq!(d.line, 8, "{d}");
    assert_eq!(d.column, 27, "{d}");
    assert_eq!(u, "\"fast\"", "underlines the value");
    assert!(d.message.contains("invalid parameters for node `gen`"), "{}", d.message);
    assert!(d.expected.as_deref().unwrap().contains("frequency_hz: f64"));
}

#[test]
fn syntax_error() {
    let (d, _) = one("syntax.ron");
    assert_eq!(d.line, 5, "{d}");
    assert!(d.message.starts_with("RON syntax"), "{}", d.message);
}

#[test]
fn all_errors_at_once() {
    let path = bad("many.ron");
    let errs = plan_file(&path).err().expect("invalid").0;
    let msgs: Vec<String> = errs.iter().map(|d| d.to_string()).collect();
    assert_eq!(errs.len(), 4, "{msgs:#?}");
    assert!(msgs[0].contains(":5:") && msgs[0].contains("rate 7 Hz"), "{msgs:#?}");
    assert!(msgs[1].contains(":6:") && msgs[1].contains("`print.in`"), "{msgs:#?}");
    assert!(msgs[2].contains(":7:") && msgs[2].contains("unknown plugin `nope`"), "{msgs:#?}");
    assert!(msgs[3].contains(":9:") && msgs[3].contains("unknown node `prnt`"), "{msgs:#?}");
    // rendered with the source underlined
    let shown = supple_runtime::Diagnostics(errs).render(false);
    assert!(shown.contains("many.ron:9:25: unknown node `prnt`"), "{shown}");
    assert!(shown.contains("4 errors found"));
}

#[test]
fn set_overrides_parameters() {
    use supple_runtime::Override;
    let path = bad("missing_param.ron");
    let o = Override::parse("gen.amplitude=[1, 2, 3, 0, 0, 0]").unwrap();
    let p = supple_runtime::load(&path, &[o]).unwrap();
    supple_runtime::plan(p, &mut registry()).expect("the override adds the missing parameter");
    assert!(Override::parse("gen.amplitude").is_err());
    assert!(Override::parse("gen.amplitude=[1, 2").unwrap_err().contains("not RON"));
    let e = supple_runtime::load(&path, &[Override::parse("nobody.x=1").unwrap()]).unwrap_err();
    assert!(e.to_string().contains("no node `nobody`"), "{e}");
    let p = supple_runtime::load(&path, &[Override::parse("clock.duration_s=0.5").unwrap()]).unwrap();
    assert_eq!(p.clock.duration_s(), Some(0.5));
}

/// Random bytes and mutations of good pipelines through the loader: errors, never panics.
#[test]
fn fuzz_pipeline_loader_never_panics() {
    let mut seeds: Vec<String> = std::fs::read_dir(bad("")).unwrap().map(|e| std::fs::read_to_string(e.unwrap().path()).unwrap()).collect();
    seeds.sort();
    let alphabet = b"(){}[]:,.\"'-> ~0123456789abcdefghijklmnopqrstuvwxyzNSR_/#!*\n";
    let mut rng = supple_testing::Xorshift::new(0x243F6A8885A308D3);
    let mut next = move || rng.next();
    let mut registry = registry();
    let iterations = supple_testing::fuzz_cases(6000, 30);
    for i in 0..iterations {
        let mut text = seeds[(next() % seeds.len() as u64) as usize].clone().into_bytes();
        if i % 5 == 0 {
            text = (0..next() % 200).map(|_| alphabet[(next() % alphabet.len() as u64) as usize]).collect();
        } else {
            for _ in 0..1 + next() % 3 {
                let at = (next() as usize) % (text.len() + 1);
                match next() % 3 {
                    0 if at < text.len() => text[at] = alphabet[(next() % alphabet.len() as u64) as usize],
                    1 if at < text.len() => {
                        text.remove(at);
                    }
                    _ => text.insert(at, alphabet[(next() % alphabet.len() as u64) as usize]),
                }
            }
        }
        let Ok(text) = String::from_utf8(text) else { continue };
        if let Ok(p) = supple_runtime::pipeline::parse_str("fuzz.ron", &text, ".".into(), &[]) {
            if let Err(d) = supple_runtime::plan(p, &mut registry) {
                for e in &d.0 {
                    assert!(e.span.end <= text.len() && e.span.start <= e.span.end, "span inside the text: {e:?}");
                    let _ = e.render(false);
                }
            }
        }
    }
}

#[test]
fn a_run_that_could_never_end() {
    let text = "Pipeline(name: \"x\", clock: Sim(rate_hz: 100, duration_s: None),\n    nodes: { \"g\": (plugin: \"test-gain\", params: (gain: 1.0)) },\n    links: [\"g.out ~> g.in\"])";
    let d = plan_text("forever.ron", text).err().expect("invalid").0;
    assert_eq!(d.len(), 1, "{d:#?}");
    assert_eq!((d[0].line, d[0].column), (1, 28)); // the clock's value
    assert!(d[0].message.contains("no source to end the run"), "{}", d[0].message);
}

#[test]
fn recording_that_is_neither_mcap_nor_csv() {
    let (d, u) = one("recording_extension.ron");
    check(
        &d,
        &u,
        7,
        18,
        "(file: \"rec.txt\", ports: [\"gen.out\"])",
        "recording file `rec.txt` is neither an .mcap nor a .csv file",
        "`.csv` (a table)",
    );
}

#[test]
fn a_compression_that_is_none_of_the_three_and_a_compressed_csv_table() {
    let (d, u) = one("recording_compression.ron");
    check(&d, &u, 7, 70, "Gzip", "compression `Gzip`", "`None`, `Lz4` or `Zstd`");
    let (d, u) = one("recording_csv_compressed.ron");
    check(&d, &u, 7, 69, "Zstd", "a CSV table is not compressed", "compression is for .mcap files");
}

#[test]
fn several_overrides_of_a_node_without_params_make_one_params_the_last_value_of_a_field_kept() {
    use supple_runtime::Override;
    let text = r#"Pipeline(name: "p", clock: Sim(rate_hz: 10, duration_s: Some(0.1)),
        nodes: { "gen": (plugin: "signal"), "out": (plugin: "printer") }, links: ["gen.out -> out.input"])"#;
    let ov: Vec<Override> = ["gen.frequency_hz=2.0", "gen.offset=[1, 0, 0, 0, 0, 0]", "gen.frequency_hz=3.0"]
        .iter()
        .map(|s| Override::parse(s).unwrap())
        .collect();
    let p = supple_runtime::pipeline::parse_str("p.ron", text, ".".into(), &ov).expect("one params for the three overrides");
    let shown = p.nodes.iter().find(|n| n.name == "gen").unwrap().params.text().to_string();
    assert!(
        shown.contains("frequency_hz: 3.0") && shown.contains("offset: [1, 0, 0, 0, 0, 0]") && !shown.contains("frequency_hz: 2.0"),
        "{shown}"
    );
}
