//! The command line's words: subcommands, their flags and what each means (clap).

use super::fit::FitFlags;
use clap::{Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

/// `supple`.
#[derive(Parser, Debug)]
#[command(
    name = "supple",
    version,
    about = "Learn collaborative impedance behaviours from demonstration and run them (Rozo et al., AAAI 2013)"
)]
pub(super) struct Cli {
    /// More log output (-v info, -vv debug).
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    pub(super) verbose: u8,
    #[command(subcommand)]
    pub(super) command: Command,
}

#[derive(Subcommand, Debug)]
pub(super) enum Command {
    /// Run a pipeline.
    Run {
        /// The pipeline file (RON).
        file: PathBuf,
        /// Override a parameter: `node.param=value` (RON value), or `clock.duration_s=2.0`.
        #[arg(long = "set", value_name = "NODE.PARAM=VALUE")]
        set: Vec<String>,
        /// Output folder (default: out/<pipeline name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// No progress bar and no statistics table.
        #[arg(long, short)]
        quiet: bool,
        /// Run only this host's nodes of a pipeline spread over hosts; its links to the
        /// other hosts go over Zenoh.
        #[arg(long)]
        host: Option<String>,
        #[command(flatten)]
        zenoh: ZenohFlags,
    },
    /// Check a pipeline without running it.
    Validate {
        /// The pipeline file (RON).
        file: PathBuf,
        /// Overrides, as for `run`.
        #[arg(long = "set", value_name = "NODE.PARAM=VALUE")]
        set: Vec<String>,
    },
    /// List the plugins: name, role, ports, parameters, origin.
    Plugins {
        /// Also load these plugin libraries.
        #[arg(long)]
        load: Vec<PathBuf>,
        /// As JSON.
        #[arg(long)]
        json: bool,
    },
    /// Draw a pipeline's graph.
    Graph {
        /// The pipeline file (RON).
        file: PathBuf,
        /// Graphviz DOT or Mermaid.
        #[arg(long, value_enum, default_value_t = GraphFormat::Dot)]
        format: GraphFormat,
    },
    /// Fit a TP-GMM to demonstrations (CSV or MCAP), optionally estimating stiffness.
    Fit(Box<FitFlags>),
    /// Robot descriptions.
    Robot {
        #[command(subcommand)]
        command: RobotCommand,
    },
    /// Print the messages of an MCAP recording as JSON lines (or a summary).
    Replay {
        /// The recording.
        file: PathBuf,
        /// Only this topic.
        #[arg(long)]
        topic: Option<String>,
        /// Only the topics, their types and message counts.
        #[arg(long)]
        summary: bool,
    },
    /// Complete an unfinished recording (the `.tmp` of a process that was killed): its
    /// whole chunks into a finished MCAP file, with summary and index.
    Recover {
        /// The unfinished recording, `NAME.mcap.tmp`.
        file: PathBuf,
        /// The finished file to write (default: the name without `.tmp`).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

/// How a host's Zenoh session is set up (with `--host`).
#[derive(clap::Args, Debug, Clone, Default)]
pub(super) struct ZenohFlags {
    /// A Zenoh endpoint to connect to, such as `tcp/192.168.1.10:7447` (repeatable).
    #[arg(long)]
    pub(super) connect: Vec<String>,
    /// A Zenoh endpoint to listen on, such as `tcp/0.0.0.0:7447` (repeatable).
    #[arg(long)]
    pub(super) listen: Vec<String>,
    /// A Zenoh JSON5 configuration file (TLS, user/password, ...); the flags apply over it.
    #[arg(long = "zenoh-config")]
    pub(super) config: Option<PathBuf>,
    /// `peer` (default) or `client`.
    #[arg(long = "zenoh-mode")]
    pub(super) mode: Option<String>,
    /// Find peers by multicast scouting (off by default).
    #[arg(long)]
    pub(super) multicast_scouting: bool,
}

#[derive(Subcommand, Debug)]
pub(super) enum RobotCommand {
    /// The pose, Jacobian, gravity torque and mass matrix of a URDF at q.
    Inspect {
        /// The URDF.
        urdf: PathBuf,
        /// Joint positions, rad, comma-separated.
        #[arg(long, allow_hyphen_values = true)]
        q: String,
        /// The link (default: the last link of the chain).
        #[arg(long)]
        link: Option<String>,
        /// As JSON (keys pose, jacobian, gravity, mass_matrix; row-major nested arrays).
        #[arg(long)]
        json: bool,
    },
}

#[derive(Copy, Clone, Debug, ValueEnum, PartialEq)]
pub(super) enum GraphFormat {
    Dot,
    Mermaid,
}
