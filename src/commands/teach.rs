//! `supple teach`: a lab's session of demonstrations, guided in the terminal (ratatui).
//! Each demonstration of the plan is prompted, recorded with the arm in gravity
//! compensation (the session pipeline's `fri` sink) while its live figures are drawn,
//! summarised from its recording, then kept, redone or discarded; at the end the lab's
//! staged file learns from what was kept (the fit and the report). The session's state
//! is `supple::lab::session`'s: `--resume` goes on where it stopped, and neither Ctrl-C
//! nor a signal ever loses a kept recording.

use super::interrupt::Interrupts;
use super::lab::{read_lab, verdicts};
use super::{EXIT_FAILURE, EXIT_INVALID, EXIT_OK};
use crate::lab::live::{Figures, Followed, LiveTap};
use crate::lab::session::Session;
use crate::lab::summary::{self, Streams, Summary};
use crate::lab::{check, Lab};
use ratatui::crossterm::event::{self, Event, KeyCode, KeyEvent, KeyEventKind, KeyModifiers};
use ratatui::layout::{Constraint, Layout};
use ratatui::style::{Color, Modifier, Style, Stylize};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Paragraph, Row, Sparkline, Table};
use ratatui::{DefaultTerminal, Frame};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// The session's topics, as its pipelines name their nodes (`supple::lab`'s contract).
struct Topics {
    pose: String,
    wrench: String,
    frame: String,
    sensor: String,
}

impl Topics {
    fn of(lab: &Lab, rehearse: bool) -> Topics {
        Topics {
            pose: "/lwr/tool".into(),
            wrench: "/load/spring".into(),
            frame: format!("/mocap/{}", lab.setup(rehearse).0.motive.bodies[0]),
            sensor: "/ft/wrench".into(),
        }
    }
    fn streams(&self) -> Streams<'_> {
        Streams { pose: &self.pose, wrench: &self.wrench, frame: &self.frame }
    }
}

/// What a key asks for.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Key {
    Space,
    Char(char),
    Quit,
}

fn key_of(k: KeyEvent) -> Option<Key> {
    if k.kind != KeyEventKind::Press {
        return None;
    }
    match k.code {
        KeyCode::Char('c') if k.modifiers.contains(KeyModifiers::CONTROL) => Some(Key::Quit),
        KeyCode::Char(' ') => Some(Key::Space),
        KeyCode::Char(c) => Some(Key::Char(c.to_ascii_lowercase())),
        KeyCode::Esc => Some(Key::Quit),
        _ => None,
    }
}

/// The next key within `wait`, if any.
fn poll_key(wait: Duration) -> Option<Key> {
    match event::poll(wait) {
        Ok(true) => match event::read() {
            Ok(Event::Key(k)) => key_of(k),
            _ => None,
        },
        _ => None,
    }
}

/// How the session's loop ended.
enum End {
    /// Every demonstration of the plan done.
    Done,
    /// The person ended it (q): resumable.
    Left,
    /// Ctrl-C or a signal: resumable; the recording in progress set aside there.
    Interrupted(Option<PathBuf>),
}

/// What the screen shows, and the words under it.
struct Screen<'a> {
    lab: &'a Lab,
    session: &'a Session,
    index: usize,
    rehearse: bool,
}

impl Screen<'_> {
    fn title(&self) -> Line<'static> {
        let (kept, discarded, all) = self.session.counts();
        let t = &self.session.takes[self.index];
        let takes = self.session.takes.iter().filter(|x| x.situation == t.situation).count();
        Line::from(vec![
            Span::styled(
                format!(" supple teach · {}{} ", self.lab.name, if self.rehearse { " · rehearsal" } else { "" }),
                Style::new().bold(),
            ),
            Span::raw(format!(
                " {} of {all}: {}, take {} of {takes} · kept {kept}, discarded {discarded}",
                t.index + 1,
                t.situation,
                t.take + 1
            )),
        ])
    }
    fn frame(&self, f: &mut Frame<'_>, body: Vec<Line<'static>>, keys: &str) {
        let [top, main, bottom] = Layout::vertical([Constraint::Length(1), Constraint::Min(3), Constraint::Length(1)]).areas(f.area());
        f.render_widget(Paragraph::new(self.title()), top);
        f.render_widget(Paragraph::new(body).block(Block::bordered()), main);
        f.render_widget(Paragraph::new(Line::from(keys.to_string()).style(Style::new().add_modifier(Modifier::REVERSED))), bottom);
    }
    fn prompt(&self, f: &mut Frame<'_>, note: Option<&str>) {
        let t = &self.session.takes[self.index];
        let mut body = vec![
            Line::from(""),
            Line::from(format!("Demonstration {} of {}: {}", t.index + 1, self.session.takes.len(), t.prompt)).bold(),
            Line::from(""),
            Line::from("When you start, the arm goes into gravity compensation (the KRC's own, the table's weight compensated):"),
            Line::from("guide it by hand. Between demonstrations it is held by its safe spring, then by the KRC."),
        ];
        if let Some(n) = note {
            body.push(Line::from(""));
            body.push(Line::from(n.to_string()).fg(Color::Yellow));
        }
        self.frame(f, body, " space: start recording   q: end the session here (--resume goes on) ");
    }
    fn recording(&self, f: &mut Frame<'_>, fig: &Figures, stopping: bool) {
        let [top, main, bottom] = Layout::vertical([Constraint::Length(1), Constraint::Min(3), Constraint::Length(1)]).areas(f.area());
        let [head, chart, table] = Layout::vertical([Constraint::Length(5), Constraint::Length(6), Constraint::Min(4)]).areas(main);
        f.render_widget(Paragraph::new(self.title()), top);
        let rec = if stopping {
            Span::styled(" ■ STOPPING: the arm ramps to its safe spring ", Style::new().fg(Color::Yellow).bold())
        } else {
            Span::styled(" ● REC ", Style::new().fg(Color::Red).bold())
        };
        let tracked = if fig.tracked {
            Span::styled("tracked", Style::new().fg(Color::Green))
        } else {
            Span::styled("NOT TRACKED", Style::new().fg(Color::Red).bold())
        };
        let lines = vec![
            Line::from(vec![rec, Span::raw(format!("  {:.1} s", fig.elapsed_s))]),
            Line::from(format!(" force {:6.1} N (peak {:.1} N)    tool speed {:.3} m/s", fig.force_n, fig.peak_force_n, fig.speed_m_s)),
            Line::from(vec![Span::raw(" task frame: "), tracked, Span::raw(format!(", lost {} times", fig.dropouts))]),
        ];
        f.render_widget(Paragraph::new(lines).block(Block::bordered().title(" recording ")), head);
        let data: Vec<u64> = fig.force_history.iter().map(|v| (v * 10.0).round().max(0.0) as u64).collect();
        f.render_widget(
            Sparkline::default()
                .data(&data)
                .block(Block::bordered().title(" |F| of the spring wrench, last 10 s "))
                .style(Style::new().fg(Color::Cyan)),
            chart,
        );
        let rows = fig.streams.iter().map(|s| {
            Row::new(vec![
                s.device.to_string(),
                s.topic.clone(),
                format!("{:.0} Hz", s.rate_hz),
                s.count.to_string(),
                format!("{} (longest {:.0} ms)", s.gaps, s.longest_gap_s * 1e3),
            ])
        });
        let widths = [Constraint::Length(9), Constraint::Length(16), Constraint::Length(9), Constraint::Length(9), Constraint::Min(10)];
        let t = Table::new(rows, widths)
            .header(Row::new(vec!["device", "stream", "rate", "samples", "gaps"]).bold())
            .block(Block::bordered().title(" devices "));
        f.render_widget(t, table);
        f.render_widget(
            Paragraph::new(
                Line::from(" space: stop recording   Ctrl-C: stop and end the session ")
                    .style(Style::new().add_modifier(Modifier::REVERSED)),
            ),
            bottom,
        );
    }
    fn summary(&self, f: &mut Frame<'_>, s: &Summary, concern: Option<&str>) {
        let mut body = vec![Line::from(""), Line::from(" The demonstration, from its recording:").bold()];
        body.extend(summary::lines(s).into_iter().map(|l| Line::from(format!(" {l}"))));
        if let Some(c) = concern {
            body.push(Line::from(""));
            body.push(Line::from(format!(" worth a redo: {c}")).fg(Color::Yellow));
        }
        self.frame(f, body, " k: keep   r: redo   d: discard ");
    }
    fn failed(&self, f: &mut Frame<'_>, why: &str) {
        let body = vec![Line::from(""), Line::from(" The recording failed:").bold().fg(Color::Red), Line::from(format!(" {why}"))];
        self.frame(f, body, " r: record it again   d: discard it   q: end the session ");
    }
}

/// A demonstration's pipeline, with the lab's devices (and, rehearsed, the take's scene).
fn take_plan(lab: &Lab, session: &Session, index: usize, rehearse: bool) -> Result<supple_runtime::Plan, String> {
    let (_, files) = lab.setup(rehearse);
    let mut set = crate::lab::device_overrides(lab, rehearse);
    if rehearse {
        set.extend(crate::lab::rehearsal_overrides(lab, &session.takes[index]));
    }
    set.push(format!("clock.duration_s={:?}", lab.max_demonstration_s));
    let ov = crate::lab::parse_overrides(&set)?;
    let p = supple_runtime::load(&files.pipeline, &ov).map_err(|d| d.render(false))?;
    supple_runtime::plan(p, &mut crate::registry()).map_err(|d| d.render(false))
}

/// The arm held by its safe spring between demonstrations (the lab's `hold` pipeline), on
/// a thread of its own until the next demonstration starts; its statistics in `hold/`.
struct Hold {
    stop: Arc<AtomicBool>,
    run: Option<std::thread::JoinHandle<Result<supple_runtime::RunReport, supple_runtime::RunError>>>,
}

impl Hold {
    /// Starts it, if the lab has a hold pipeline.
    /// Its pipeline, planned with the lab's arm, if the lab has one.
    fn plan(lab: &Lab, rehearse: bool) -> Result<Option<supple_runtime::Plan>, String> {
        let Some(file) = lab.setup(rehearse).1.hold.clone() else { return Ok(None) };
        let ov = crate::lab::parse_overrides(&crate::lab::arm_overrides(lab, rehearse))?;
        let p = supple_runtime::load(&file, &ov).map_err(|d| d.render(false))?;
        supple_runtime::plan(p, &mut crate::registry()).map(Some).map_err(|d| d.render(false))
    }
    fn start(lab: &Lab, rehearse: bool, dir: &Path) -> Result<Option<Hold>, String> {
        let Some(plan) = Hold::plan(lab, rehearse)? else { return Ok(None) };
        let stop = Arc::new(AtomicBool::new(false));
        let (flag, out) = (stop.clone(), dir.join("hold"));
        let run = std::thread::Builder::new()
            .name("hold".into())
            .spawn(move || {
                let mut opts = supple_runtime::RunOptions::new(out);
                opts.stop = Some(&flag);
                supple_runtime::run(&plan, opts)
            })
            .map_err(|e| e.to_string())?;
        Ok(Some(Hold { stop, run: Some(run) }))
    }
    /// Winds it down (the sink stays at its safe spring) and waits for it.
    fn end(&mut self) -> Result<(), String> {
        self.stop.store(true, Ordering::SeqCst);
        match self.run.take().map(|r| r.join()) {
            Some(Ok(Err(e))) => Err(format!("the hold between demonstrations: {e}")),
            Some(Err(_)) => Err("the hold between demonstrations ended in a panic".into()),
            _ => Ok(()),
        }
    }
}

impl Drop for Hold {
    fn drop(&mut self) {
        // (the next recording's pipeline meets the same device and says so on the screen)
        if let Err(e) = self.end() {
            tracing::warn!("{e}");
        }
    }
}

/// How one recording ended.
enum Recorded {
    Complete,
    Interrupted,
    Failed(String),
}

/// Records demonstration `index` into `attempt`, drawing its figures; space stops it,
/// Ctrl-C (or a signal) too and ends the session.
fn record(term: &mut DefaultTerminal, screen: &Screen<'_>, plan: &supple_runtime::Plan, attempt: &Path, signals: &AtomicBool) -> Recorded {
    let lab = screen.lab;
    let topics = Topics::of(lab, screen.rehearse);
    let (d, _) = lab.setup(screen.rehearse);
    let followed = vec![
        Followed { topic: topics.pose.clone(), device: "KRC", period_s: d.krc.cycle_ms / 1000.0 },
        Followed { topic: topics.frame.clone(), device: "Motive", period_s: 1.0 / d.motive.rate_hz },
        Followed { topic: topics.sensor.clone(), device: "Net F/T", period_s: (1.0 / d.netft.rate_hz).max(0.001) },
        Followed { topic: topics.wrench.clone(), device: "spring", period_s: d.krc.cycle_ms / 1000.0 },
    ];
    let shared = Arc::new(Mutex::new(Figures::default()));
    let mut tap = LiveTap::new(shared.clone(), followed, &topics.pose, &topics.wrench, &topics.frame);
    let stop = AtomicBool::new(false);
    let mut interrupted = false;
    let result = std::thread::scope(|s| {
        let run = s.spawn(|| {
            let mut opts = supple_runtime::RunOptions::new(attempt);
            opts.stop = Some(&stop);
            opts.tap = Some(&mut tap);
            supple_runtime::run(plan, opts)
        });
        let mut fig = Figures::default();
        while !run.is_finished() {
            if let Ok(g) = shared.lock() {
                fig.clone_from(&g);
            }
            let stopping = stop.load(Ordering::SeqCst);
            let _ = term.draw(|f| screen.recording(f, &fig, stopping));
            match poll_key(Duration::from_millis(50)) {
                Some(Key::Space) => stop.store(true, Ordering::SeqCst),
                Some(Key::Quit) => {
                    interrupted = true;
                    stop.store(true, Ordering::SeqCst);
                }
                _ => {}
            }
            if signals.load(Ordering::SeqCst) {
                interrupted = true;
                stop.store(true, Ordering::SeqCst);
            }
        }
        run.join()
    });
    match result {
        _ if interrupted => Recorded::Interrupted,
        Ok(Ok(_)) => Recorded::Complete,
        Ok(Err(e)) => Recorded::Failed(e.to_string()),
        Err(_) => Recorded::Failed("the run ended in a panic".into()),
    }
}

/// Waits for one of `keys` (Ctrl-C and a signal are always heard), drawing with `draw`.
fn choose(term: &mut DefaultTerminal, signals: &AtomicBool, keys: &[char], mut draw: impl FnMut(&mut Frame<'_>)) -> Key {
    loop {
        let _ = term.draw(&mut draw);
        if signals.load(Ordering::SeqCst) {
            return Key::Quit;
        }
        match poll_key(Duration::from_millis(100)) {
            Some(Key::Quit) => return Key::Quit,
            Some(Key::Space) if keys.contains(&' ') => return Key::Space,
            Some(Key::Char(c)) if keys.contains(&c) => return Key::Char(c),
            _ => {}
        }
    }
}

/// The session's loop, each demonstration still to do in turn.
fn session_loop(
    term: &mut DefaultTerminal,
    lab: &Lab,
    session: &mut Session,
    rehearse: bool,
    signals: &AtomicBool,
    first: Option<String>,
) -> Result<End, String> {
    let topics = Topics::of(lab, rehearse);
    let mut note = first;
    while let Some(i) = session.next() {
        let plan = take_plan(lab, session, i, rehearse)?;
        let mut hold = Hold::start(lab, rehearse, &session.dir)?;
        let go = {
            let screen = Screen { lab, session, index: i, rehearse };
            choose(term, signals, &[' ', 'q'], |f| screen.prompt(f, note.as_deref()))
        };
        match go {
            Key::Space => {}
            Key::Char('q') => return Ok(End::Left),
            _ => return Ok(End::Interrupted(None)),
        }
        // a hold that failed is said with the next note, not fatal: the recording meets
        // the same device (and says so)
        let hold_failed = hold.as_mut().map(Hold::end).and_then(Result::err);
        let attempt = session.attempt_dir(i)?;
        let recorded = {
            let screen = Screen { lab, session, index: i, rehearse };
            record(term, &screen, &plan, &attempt, signals)
        };
        let summary = match recorded {
            Recorded::Interrupted => return Ok(End::Interrupted(Some(session.set_aside(&attempt)?))),
            Recorded::Complete => summary::summarise(&attempt.join("demo.mcap"), &topics.streams()),
            Recorded::Failed(e) => Err(e),
        };
        let _hold = Hold::start(lab, rehearse, &session.dir)?;
        let screen = Screen { lab, session, index: i, rehearse };
        let decision = match &summary {
            Ok(s) => {
                let concern = s.concern(&topics.streams());
                choose(term, signals, &['k', 'r', 'd'], |f| screen.summary(f, s, concern.as_deref()))
            }
            Err(e) => match choose(term, signals, &['r', 'd', 'q'], |f| screen.failed(f, e)) {
                Key::Char('q') => Key::Quit,
                k => k,
            },
        };
        let said = match (decision, summary) {
            (Key::Char('k'), Ok(s)) => format!("kept: {}", session.keep(i, &attempt, s.json())?.display()),
            (Key::Char('r'), _) => {
                session.drop_attempt(i, &attempt, false)?;
                "recording dropped: the same demonstration again".into()
            }
            (Key::Char('d'), _) => {
                session.drop_attempt(i, &attempt, true)?;
                "discarded: on to the next".into()
            }
            _ => return Ok(End::Interrupted(Some(session.set_aside(&attempt)?))),
        };
        note = Some(match hold_failed {
            Some(e) => format!("{said}; before it, {e}"),
            None => said,
        });
    }
    Ok(End::Done)
}

/// The lab's staged file on the kept demonstrations: the model and the report.
fn learn(lab: &Lab, session: &mut Session, rehearse: bool, stop: &AtomicBool) -> Result<(PathBuf, PathBuf), String> {
    let (_, files) = lab.setup(rehearse);
    let decl = match supple_runtime::pipeline::load_any(&files.learn, &[]) {
        Ok(supple_runtime::pipeline::PipelineFile::Stages(d)) => d,
        Ok(_) => return Err(format!("{}: a staged file was expected (the fit and the report)", files.learn.display())),
        Err(d) => return Err(d.render(false)),
    };
    let mut registry = crate::registry();
    supple_runtime::stages::check(&decl, &mut registry, &session.dir).map_err(|d| d.render(false))?;
    let mut progress = super::run::say_stage_event;
    let outcome =
        supple_runtime::stages::run_stages(&decl, &mut registry, &session.dir, Some(stop), &mut progress).map_err(|e| e.to_string())?;
    if outcome.interrupted {
        return Err("interrupted while learning: the kept demonstrations are in demos/; `--resume` learns again".into());
    }
    let model = session.dir.join("fit").join("model-wls-higham.ron");
    let report = session.dir.join("report.html");
    session.file.learned = Some(serde_json::json!({"model": model.display().to_string(), "report": report.display().to_string()}));
    session.save()?;
    Ok((model, report))
}

pub(super) fn cmd_teach(lab_path: &Path, out: &Path, resume: bool, rehearse: bool, no_check: bool) -> i32 {
    let lab = match read_lab(lab_path) {
        Ok(l) => l,
        Err(code) => return code,
    };
    if !std::io::stdout().is_terminal() {
        eprintln!("error: supple teach guides a session in the terminal: run it in one (a terminal, tmux or ssh -t)");
        return EXIT_INVALID;
    }
    let mut session = match if resume { Session::resume(out, &lab, rehearse) } else { Session::create(out, &lab, rehearse) } {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_INVALID;
        }
    };
    // every demonstration's pipeline is checked before the first runs
    for i in 0..session.takes.len() {
        if let Err(e) = take_plan(&lab, &session, i, rehearse) {
            eprint!("{e}");
            eprintln!("error: demonstration {}'s pipeline is invalid", i + 1);
            return EXIT_INVALID;
        }
    }
    let mut checked = None;
    if let Err(e) = Hold::plan(&lab, rehearse) {
        eprint!("{e}");
        eprintln!("error: the hold between demonstrations is invalid");
        return EXIT_INVALID;
    }
    if !no_check && session.next().is_some() {
        eprintln!("checking the {}devices (`supple lab check`):", if rehearse { "simulated " } else { "" });
        match verdicts(&lab, rehearse, out) {
            Ok(v) => {
                eprint!("{}", check::render(&v));
                if !check::all_well(&v) {
                    eprintln!("not starting: mend what FAIL says (or --no-check)");
                    return EXIT_FAILURE;
                }
                let warned = v.iter().filter(|x| x.level == check::Level::Warn).map(|x| x.device).collect::<Vec<_>>();
                checked = Some(match warned.is_empty() {
                    true => "the devices were checked: all well".to_string(),
                    false => format!("the devices were checked: all usable; worth a look (`supple lab check`): {}", warned.join(", ")),
                });
            }
            Err(e) => {
                eprintln!("error: {e}");
                return EXIT_FAILURE;
            }
        }
    }
    let interrupts = Interrupts::install(out);
    // the screen is the session's: the logs go to its folder meanwhile
    let log = out.join("teach.log");
    super::logs_to(std::fs::OpenOptions::new().create(true).append(true).open(&log).ok());
    let mut term = ratatui::init();
    let ended = session_loop(&mut term, &lab, &mut session, rehearse, interrupts.flag(), checked);
    ratatui::restore();
    super::logs_to(None);
    let (kept, discarded, all) = session.counts();
    let resume_hint = format!(
        "`supple teach {} --out {} --resume{}` goes on",
        lab_path.display(),
        out.display(),
        if rehearse { " --rehearse" } else { "" }
    );
    match ended {
        Err(e) => {
            eprintln!("error: {e}");
            eprintln!("{kept} demonstrations kept in {}; {resume_hint}", out.join("demos").display());
            EXIT_FAILURE
        }
        Ok(End::Left) => {
            println!("session left after {kept} kept and {discarded} discarded of {all}; {resume_hint}");
            EXIT_OK
        }
        Ok(End::Interrupted(set_aside)) => {
            let aside = set_aside.map(|p| format!("; the demonstration in progress is set aside in {}", p.display())).unwrap_or_default();
            println!("interrupted: {kept} demonstrations kept in {}{aside}; {resume_hint}", out.join("demos").display());
            interrupts.received().map_or(130, |(_, code)| code)
        }
        Ok(End::Done) if kept == 0 => {
            println!("the session is over, with no demonstration kept: nothing to learn from");
            EXIT_FAILURE
        }
        Ok(End::Done) => {
            println!("the session is over: {kept} kept, {discarded} discarded; learning from the kept ones");
            match learn(&lab, &mut session, rehearse, interrupts.flag()) {
                Ok((model, report)) => {
                    println!("the model: {}", model.display());
                    println!("the report: {} (and report.json beside it)", report.display());
                    println!("next: `supple reproduce {} --model {}`", lab_path.display(), model.display());
                    EXIT_OK
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    EXIT_FAILURE
                }
            }
        }
    }
}
