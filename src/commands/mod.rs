//! The subcommands. Exit codes: 0 ok, 2 invalid input (diagnostics on stderr), 1 a
//! failure while running.

mod args;
mod calibrate;
mod devices;
mod fit;
mod graph;
mod inspect;
mod interrupt;
mod lab;
#[cfg(feature = "live")]
mod live;
#[cfg(feature = "distributed")]
mod network;
mod network_flags;
mod new;
mod plugins;
mod recover;
mod replay;
mod retrieve;
mod run;
#[cfg(feature = "lab")]
mod teach;
#[cfg(feature = "distributed")]
mod topic;

use args::{CalibrateCommand, Cli, Command, LabCommand, NatNetCommand, NetFtCommand, NewCommand, RobotCommand, SimCommand};
use clap::Parser;
use std::ffi::OsString;
use std::io::IsTerminal;
use std::path::Path;
use supple_runtime::{Diagnostics, Override, Registry};

/// Exit code: success.
pub const EXIT_OK: i32 = 0;
/// Exit code: failure while running.
pub const EXIT_FAILURE: i32 = 1;
/// Exit code: invalid input.
pub const EXIT_INVALID: i32 = 2;

fn init_logs(verbose: u8) {
    let level = match verbose {
        0 => tracing::Level::WARN,
        1 => tracing::Level::INFO,
        _ => tracing::Level::DEBUG,
    };
    let _ = tracing_subscriber::fmt().with_max_level(level).with_writer(|| LogWriter).with_ansi(std::io::stderr().is_terminal()).try_init();
}

/// Where the logs go while a terminal UI owns the screen (`supple teach`): a file; else
/// standard error.
static LOG_FILE: std::sync::Mutex<Option<std::fs::File>> = std::sync::Mutex::new(None);

/// Sends the logs to `file` from now on (`None`: standard error again).
#[cfg(feature = "lab")]
pub(super) fn logs_to(file: Option<std::fs::File>) {
    if let Ok(mut f) = LOG_FILE.lock() {
        *f = file;
    }
}

/// The logs' writer: the file of [`logs_to`], or standard error.
struct LogWriter;

impl std::io::Write for LogWriter {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        match LOG_FILE.lock().ok().as_mut().and_then(|f| f.as_mut()) {
            Some(f) => f.write(buf),
            None => std::io::stderr().write(buf),
        }
    }
    fn flush(&mut self) -> std::io::Result<()> {
        match LOG_FILE.lock().ok().as_mut().and_then(|f| f.as_mut()) {
            Some(f) => f.flush(),
            None => std::io::stderr().flush(),
        }
    }
}

/// Runs the command line; returns the exit code.
pub fn main(args: Vec<OsString>) -> i32 {
    let cli = match Cli::try_parse_from(args) {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { EXIT_INVALID } else { EXIT_OK };
            let _ = e.print();
            return code;
        }
    };
    init_logs(cli.verbose);
    match cli.command {
        Command::Run { file, set, out, quiet, host, ros2_domain, realtime, summary_every, live, live_speed, live_rate, load, zenoh } => {
            run::cmd_run(
                &file,
                &set,
                run::RunFlags { out, quiet, host, ros2_domain, realtime, summary_every, live, live_speed, live_rate, load, zenoh },
            )
        }
        Command::Router { listen, config } => {
            #[cfg(feature = "distributed")]
            return topic::cmd_router(&listen, config.as_deref());
            #[cfg(not(feature = "distributed"))]
            return left_out(crate::Part::Distributed, "`supple router`", (listen, config));
        }
        Command::Validate { file, set, load } => run::cmd_validate(&file, &set, &load),
        Command::New { command: NewCommand::Plugin { name, role, path, git, rev } } => {
            new::cmd_new_plugin(&name, &role, path.as_deref(), new::ApiSource::from_flags(git, rev))
        }
        Command::Plugins { load, json } => plugins::cmd_plugins(&load, json),
        Command::Graph { file, format } => graph::cmd_graph(&file, format),
        Command::Replay { file, live: Some(addr), speed, .. } => {
            #[cfg(feature = "live")]
            return live::cmd_replay_live(&file, addr.as_deref(), speed);
            #[cfg(not(feature = "live"))]
            return left_out(crate::Part::Live, "`supple replay --live`", (file, addr, speed));
        }
        Command::Replay { file, topic, summary, .. } => replay::cmd_replay(&file, topic.as_deref(), summary),
        Command::Fit(flags) => fit::cmd_fit(*flags),
        Command::Retrieve { model, frames, input, out } => retrieve::cmd_retrieve(&model, &frames, &input, &out),
        #[cfg(not(feature = "distributed"))]
        Command::Topic { command } => left_out(crate::Part::Distributed, "`supple topic`", command),
        #[cfg(feature = "distributed")]
        Command::Topic { command } => match command {
            args::TopicCommand::List { ros2, json, wait, zenoh } => topic::cmd_list(&zenoh.options_for(None, 5.0, true), &ros2, json, wait),
            args::TopicCommand::Echo { key_expr, ros2, count, duration, json, zenoh } => {
                topic::cmd_echo(&zenoh.options_for(None, 5.0, true), &key_expr, &ros2, count, duration, json)
            }
            args::TopicCommand::Hz { key_expr, ros2, duration, settle, json, zenoh } => {
                topic::cmd_hz(&zenoh.options_for(None, 5.0, true), &key_expr, &ros2, duration, settle, json)
            }
        },
        Command::Sim { command: SimCommand::NatnetServer(f) } => devices::cmd_sim_natnet(f),
        Command::Sim { command: SimCommand::Netft(f) } => devices::cmd_sim_netft(f),
        Command::Sim { command: SimCommand::Krc(f) } => devices::cmd_sim_krc(f),
        Command::Natnet { command: NatNetCommand::Listen(f) } => devices::cmd_natnet_listen(f),
        Command::Natnet { command: NatNetCommand::Decode { files, version, json } } => {
            devices::cmd_natnet_decode(&files, version.as_deref(), json)
        }
        Command::Netft { command: NetFtCommand::Stream(f) } => devices::cmd_netft_stream(f),
        Command::Netft { command: NetFtCommand::Bias { sensor } } => devices::cmd_netft_bias(&sensor),
        Command::Calibrate { command: CalibrateCommand::Mocap(f) } => calibrate::cmd_calibrate_mocap(f),
        Command::Lab { command: LabCommand::Check { lab, rehearse, json, out } } => lab::cmd_lab_check(&lab, rehearse, json, &out),
        Command::Teach { lab, out, resume, rehearse, no_check } => {
            #[cfg(feature = "lab")]
            return teach::cmd_teach(&lab, &out, resume, rehearse, no_check);
            #[cfg(not(feature = "lab"))]
            return left_out(crate::Part::Lab, "`supple teach`", (lab, out, resume, rehearse, no_check));
        }
        Command::Reproduce { lab, model, out, rehearse, situation, live, duration } => {
            lab::cmd_reproduce(&lab, lab::ReproduceFlags { model, out, rehearse, situation, live, duration })
        }
        Command::Recover { file, out } => recover::cmd_recover(&file, out.as_deref()),
        Command::Robot { command: RobotCommand::Inspect { urdf, q, link, json } } => match inspect::run(&urdf, &q, link.as_deref(), json) {
            Ok(()) => EXIT_OK,
            Err(m) => {
                eprintln!("error: {m}");
                EXIT_INVALID
            }
        },
    }
}

/// A command of a part this build leaves out: says which feature brings it (`_args`, the
/// command's own, unused here).
#[cfg(not(all(feature = "distributed", feature = "live", feature = "lab")))]
fn left_out<T>(part: crate::Part, what: &str, _args: T) -> i32 {
    eprintln!("error: {}", part.needed_by(what));
    EXIT_INVALID
}

fn color() -> bool {
    std::io::stderr().is_terminal()
}

/// A progress bar of `len` steps drawn with `template` (the default style if the template
/// does not parse), as every command's bars look.
pub(super) fn styled_bar(len: u64, template: &str) -> indicatif::ProgressBar {
    let b = indicatif::ProgressBar::new(len);
    b.set_style(
        indicatif::ProgressStyle::with_template(template).unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()).progress_chars("=> "),
    );
    b
}

pub(super) fn report_invalid(d: &Diagnostics) -> i32 {
    eprint!("{}", d.render(color()));
    EXIT_INVALID
}

pub(super) fn overrides(set: &[String]) -> Result<Vec<Override>, i32> {
    set.iter().map(|s| Override::parse(s)).collect::<Result<Vec<_>, _>>().map_err(|e| {
        eprintln!("error: {e}");
        EXIT_INVALID
    })
}

/// Loads the `--load` libraries into the registry; a library that does not load is an
/// invalid input, said with the system's reason.
pub(super) fn load_libraries(registry: &mut Registry, libraries: &[std::path::PathBuf]) -> Result<(), i32> {
    for lib in libraries {
        if let Err(e) = registry.load(lib) {
            eprintln!("error: --load {}: {}", lib.display(), e.message);
            return Err(EXIT_INVALID);
        }
    }
    Ok(())
}

pub(super) fn load_and_plan(file: &Path, set: &[String], registry: &mut Registry) -> Result<supple_runtime::Plan, i32> {
    let ov = overrides(set)?;
    let p = supple_runtime::load(file, &ov).map_err(|d| report_invalid(&d))?;
    supple_runtime::plan(p, registry).map_err(|d| report_invalid(&d))
}
