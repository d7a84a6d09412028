//! The demonstration data at scale: frames stored once per run of equal steps, the CSV
//! reader's fast path against what the file says, and its refusals; the parallel loader
//! joins files in order and reports the first bad one.

use std::path::{Path, PathBuf};
use supple_testing::Scratch;
use supple_tpgmm::data::{read_csv, TaskData};
use supple_tpgmm::fit_job::{load_demos, FitArgs, Select};
use supple_tpgmm::FitOptions;

fn tmp(name: &str) -> Scratch {
    Scratch::new("data", name)
}

/// A CSV of D = 2, P = 2 with `rows` rows; frame 1 is `scale`·I at offset (b, 0), and
/// `frame_at(n)` gives (scale, b) for row n.
fn csv(rows: usize, frame_at: impl Fn(usize) -> (f64, f64)) -> String {
    let mut s = String::from("t,xi_0,xi_1");
    for j in 0..2 {
        s.push_str(&format!(",A{j}_0_0,A{j}_0_1,A{j}_1_0,A{j}_1_1,b{j}_0,b{j}_1"));
    }
    s.push('\n');
    for n in 0..rows {
        let (sc, b) = frame_at(n);
        s.push_str(&format!(
            "{},{},{},1,0,0,1,0,0,{sc},0,0,{sc},{b},0\n",
            n as f64 * 0.01,
            (n as f64 * 0.37).sin(),
            (n as f64 * 0.11).cos()
        ));
    }
    s
}

fn set_field(line: &str, i: usize, v: &str) -> String {
    let mut f: Vec<&str> = line.split(',').collect();
    f[i] = v;
    f.join(",")
}

fn read(dir: &Path, name: &str, text: &str) -> Result<TaskData, String> {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    let mut d = TaskData::new(0, 2);
    read_csv(&path, &mut d).map_err(|e| e.to_string())?;
    Ok(d)
}

#[test]
fn constant_frames_are_stored_once_and_moving_ones_per_change() {
    let dir = tmp("layout");
    let constant = read(&dir, "c.csv", &csv(1000, |_| (2.0, 0.5))).unwrap();
    assert_eq!((constant.len(), constant.frame_sets()), (1000, 1));
    // the data hold ξ, t and an index per step, and one frame set
    assert_eq!(constant.bytes(), 1000 * (8 * 3 + 4) + 8 * (2 * 4 + 2 * 2));
    // frames that change every 10 rows, and at every row
    let runs = read(&dir, "r.csv", &csv(1000, |n| (2.0 + (n / 10) as f64, 0.5))).unwrap();
    assert_eq!(runs.frame_sets(), 100);
    let moving = read(&dir, "m.csv", &csv(1000, |n| (2.0, n as f64))).unwrap();
    assert_eq!(moving.frame_sets(), 1000);
    // every step's frames are the file's, whatever the layout
    for (d, f) in [
        (&constant, &(|_| (2.0, 0.5)) as &dyn Fn(usize) -> (f64, f64)),
        (&runs, &|n| (2.0 + (n / 10) as f64, 0.5)),
        (&moving, &|n| (2.0, n as f64)),
    ] {
        for n in [0, 9, 10, 11, 500, 999] {
            let (sc, b) = f(n);
            assert_eq!(d.a_at(n, 0), &[1.0, 0.0, 0.0, 1.0]);
            assert_eq!(d.a_at(n, 1), &[sc, 0.0, 0.0, sc]);
            assert_eq!(d.b_at(n, 1), &[b, 0.0]);
            assert_eq!(d.xi_at(n), &[(n as f64 * 0.37).sin(), (n as f64 * 0.11).cos()]);
        }
    }
    // the frame-local data are A⁻¹(ξ − b) for each step's own frames
    let local = runs.local();
    let n = runs.len();
    for i in [0, 15, 999] {
        let (sc, b) = (2.0 + (i / 10) as f64, 0.5);
        assert!((local[1][i] - (runs.xi_at(i)[0] - b) / sc).abs() < 1e-15);
        assert!((local[1][n + i] - runs.xi_at(i)[1] / sc).abs() < 1e-15);
    }
}

#[test]
fn the_reader_takes_what_a_csv_may_hold() {
    let dir = tmp("forms");
    let plain = csv(50, |n| (2.0, if n < 20 { 0.5 } else { 0.7 }));
    let want = read(&dir, "plain.csv", &plain).unwrap();
    // CRLF line ends, blanks around fields, quoted numbers, blank lines, no final newline,
    // and the same frames written another way ("2" and "2.0") in one row
    let crlf = plain.replace('\n', "\r\n");
    let spaced = plain.replace(',', " , ");
    // ξ_0 and a frame field quoted
    let quoted = plain
        .lines()
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            if l.starts_with('t') {
                return l.to_string();
            }
            set_field(&set_field(l, 1, &format!("\"{}\"", f[1])), 13, &format!(" \"{}\" ", f[13]))
        })
        .collect::<Vec<_>>()
        .join("\n");
    let blank = plain.replacen('\n', "\n\n", 3);
    let unended = plain.trim_end().to_string();
    let rewritten = plain.replacen(",2,0,0,2,0.5,0\n", ",2.0,0,0,2.00,0.5,0\n", 1);
    for (name, text) in
        [("crlf", crlf), ("spaced", spaced), ("quoted", quoted), ("blank", blank), ("unended", unended), ("rewritten", rewritten)]
    {
        let got = read(&dir, &format!("{name}.csv"), &text).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(got.xi, want.xi, "{name}");
        assert_eq!(got.t, want.t, "{name}");
        assert_eq!(
            (got.frame_a.clone(), got.frame_b.clone(), got.frame_of.clone()),
            (want.frame_a.clone(), want.frame_b.clone(), want.frame_of.clone()),
            "{name}"
        );
    }
    // columns in another order
    let mut lines: Vec<Vec<String>> = plain.lines().map(|l| l.split(',').map(str::to_string).collect()).collect();
    for l in &mut lines {
        l.reverse();
    }
    let reversed = lines.iter().map(|l| l.join(",")).collect::<Vec<_>>().join("\n") + "\n";
    let got = read(&dir, "reversed.csv", &reversed).unwrap();
    assert_eq!((got.xi, got.frame_b), (want.xi, want.frame_b));
}

#[test]
fn bad_files_are_refused_where_they_go_wrong() {
    let dir = tmp("bad");
    let good = csv(30, |n| (2.0, if n < 12 { 0.5 } else { 0.7 }));
    let edit_line = |line: usize, f: &dyn Fn(&str) -> String| -> String {
        good.lines().enumerate().map(|(i, l)| if i + 1 == line { f(l) } else { l.to_string() }).collect::<Vec<_>>().join("\n") + "\n"
    };
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        // a frame field that is not a number, in a row whose frames change (line 14 = row 12)
        ("frame-nan", edit_line(14, &|l| l.replacen(",0.7,", ",nan,", 1)), vec!["row 14", "column `b1_0`", "not finite"]),
        // and in a row whose other frame fields are the last row's
        ("frame-text", edit_line(20, &|l| l.replacen(",0.7,", ",x7,", 1)), vec!["row 20", "column `b1_0`", "`x7` is not a number"]),
        ("short", edit_line(9, &|l| l.rsplit_once(',').unwrap().0.to_string()), vec!["row 9", "found 14 fields, expected 15"]),
        ("cut", good[..good.len() - 9].to_string(), vec!["row 31", "expected 15"]),
        ("latin1", edit_line(5, &|l| l.replacen(",1,0,0,1,", ",1,0\u{e9},0,1,", 1)), vec!["row 5", "column `A0_0_1`", "not a number"]),
        ("singular", edit_line(16, &|l| l.replacen(",2,0,0,2,", ",0,0,0,0,", 1)), vec!["row 16", "A1_*", "singular"]),
        ("xi-inf", edit_line(3, &|l| set_field(l, 1, "inf")), vec!["row 3", "column `xi_0`", "not finite"]),
        ("empty", String::new(), vec!["empty"]),
        ("header-only", good.lines().next().unwrap().to_string() + "\n", vec!["no data rows"]),
    ];
    for (name, text, expect) in cases {
        let e = read(&dir, &format!("{name}.csv"), &text).err().unwrap_or_else(|| panic!("{name} was taken"));
        for x in expect {
            assert!(e.contains(x), "{name}: `{x}` not in: {e}");
        }
    }
    // a file of non-UTF-8 bytes in a field
    let mut bytes = good.clone().into_bytes();
    let at = bytes.iter().rposition(|&b| b == b'1').unwrap();
    bytes[at] = 0xff;
    let path = dir.join("bytes.csv");
    std::fs::write(&path, &bytes).unwrap();
    let e = read_csv(&path, &mut TaskData::new(0, 2)).unwrap_err().to_string();
    assert!(e.contains("row 31") && e.contains("not a number"), "{e}");
    // a refused file leaves the data as they were
    let mut d = TaskData::new(0, 2);
    std::fs::write(dir.join("ok.csv"), &good).unwrap();
    read_csv(&dir.join("ok.csv"), &mut d).unwrap();
    let before = (d.len(), d.frame_sets(), d.demos.len());
    std::fs::write(dir.join("late.csv"), edit_line(25, &|l| l.replacen(",0.7,", ",oops,", 1))).unwrap();
    assert!(read_csv(&dir.join("late.csv"), &mut d).is_err());
    assert_eq!((d.len(), d.frame_sets(), d.demos.len()), before);
}

fn args() -> FitArgs {
    FitArgs {
        demos: vec![],
        components: "2".into(),
        select: Select::Bic,
        frames: 2,
        opts: FitOptions::default(),
        estimator: None,
        estimator_params: "()".into(),
        force_vars: [0, 0, 0],
        max_stiffness: None,
        out: PathBuf::new(),
        json: None,
        pose_topic: String::new(),
        wrench_topic: String::new(),
        frame_topics: vec![],
        sample_hz: None,
        max_frame_age_s: None,
    }
}

#[test]
fn files_load_in_parallel_and_join_in_order() {
    let dir = tmp("parallel");
    let files: Vec<PathBuf> = (0..7)
        .map(|m| {
            let p = dir.join(format!("d{m}.csv"));
            std::fs::write(&p, csv(100 + 10 * m, move |n| (2.0 + m as f64, n as f64 * 0.0))).unwrap();
            p
        })
        .collect();
    let one = load_demos(&files, &args(), 1, &mut |_, _| {}).unwrap();
    let mut calls = vec![];
    let two = load_demos(&files, &args(), 2, &mut |done, total| calls.push((done, total))).unwrap();
    assert_eq!(
        (one.xi.clone(), one.t.clone(), one.frame_of.clone(), one.frame_a.clone()),
        (two.xi.clone(), two.t.clone(), two.frame_of.clone(), two.frame_a.clone())
    );
    assert_eq!(two.demos.iter().map(|d| d.len).collect::<Vec<_>>(), (0..7).map(|m| 100 + 10 * m).collect::<Vec<_>>());
    assert_eq!(two.frame_sets(), 7);
    let total: u64 = files.iter().map(|f| std::fs::metadata(f).unwrap().len()).sum();
    assert_eq!(calls.last(), Some(&(total, total)), "the last progress is every byte");
    // two bad files: the first in the files' order is the one said, on any thread count
    std::fs::write(&files[2], "t,xi_0\n1,2\n").unwrap();
    std::fs::write(&files[5], "nonsense").unwrap();
    for threads in [1, 2, 4] {
        let e = load_demos(&files, &args(), threads, &mut |_, _| {}).unwrap_err();
        assert!(e.contains("d2.csv"), "{threads} threads: {e}");
    }
    // a file of another D
    std::fs::write(&files[2], "t,xi_0,A0_0_0,b0_0,A1_0_0,b1_0\n0,1,1,0,1,0\n").unwrap();
    std::fs::write(&files[5], csv(10, |_| (2.0, 0.0))).unwrap();
    let e = load_demos(&files, &args(), 2, &mut |_, _| {}).unwrap_err();
    assert!(e.contains("d2.csv") && e.contains("D = 1"), "{e}");
}

/// Random bytes and mutations of a good demonstration through the CSV reader: an error
/// naming the file, or data whose every value is finite and whose frames are as many as
/// its steps say (never a panic, never a NaN passed on).
#[test]
fn mutated_csv_files_are_refused_or_read_whole_and_finite() {
    let dir = tmp("csv-fuzz");
    let good = csv(12, |n| (1.0 + n as f64 * 0.1, 0.5));
    let alphabet = b"0123456789.,-+eE \nnaNinf\"\r\t";
    let mut rng = supple_testing::Xorshift::new(0x2545F4914F6CDD1D);
    let mut next = move || rng.next();
    let iterations = supple_testing::fuzz_cases(3000, 60);
    let (mut read_ok, mut refused) = (0, 0);
    for i in 0..iterations {
        let mut text = good.clone().into_bytes();
        if i % 10 == 0 {
            text = (0..next() % 300).map(|_| next() as u8).collect();
        } else {
            for _ in 0..1 + next() % 3 {
                let at = (next() as usize) % (text.len() + 1);
                let c = alphabet[(next() % alphabet.len() as u64) as usize];
                match next() % 4 {
                    0 if at < text.len() => text[at] = c,
                    1 if at < text.len() => {
                        text.remove(at);
                    }
                    2 => text.truncate(at),
                    _ => text.insert(at, c),
                }
            }
        }
        let path = dir.join("fuzz.csv");
        std::fs::write(&path, &text).unwrap();
        let mut d = TaskData::new(0, 2);
        match read_csv(&path, &mut d) {
            Ok(()) => {
                read_ok += 1;
                assert!(
                    d.xi.iter().chain(&d.t).chain(&d.frame_a).chain(&d.frame_b).all(|v| v.is_finite()),
                    "case {i}: a non-finite value read"
                );
                assert_eq!(d.xi.len(), d.len() * d.dim, "case {i}");
                assert!(d.frame_of.iter().all(|&f| (f as usize) * d.frames * d.dim * d.dim < d.frame_a.len().max(1)), "case {i}");
            }
            Err(e) => {
                refused += 1;
                assert!(e.to_string().contains("fuzz.csv"), "case {i}: the error names the file: {e}");
            }
        }
    }
    assert!(read_ok > 0 && refused > 0, "{read_ok} read, {refused} refused");
}
