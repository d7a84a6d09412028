//! The command line's words: subcommands, their flags and what each means (clap).

use super::fit::FitFlags;
use super::network_flags::{Ros2Flags, ZenohFlags};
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
        /// Also publish outputs as ROS 2 topics (rmw_zenoh's format) in this domain, as a
        /// `ros2:` section does (over the file's domain).
        #[arg(long, value_name = "N")]
        ros2_domain: Option<u32>,
        /// Run the ticks under SCHED_FIFO at this priority, 1 to 99 (root, CAP_SYS_NICE or
        /// an rtprio limit): the control loop before every ordinary thread.
        #[arg(long, value_name = "PRIORITY")]
        realtime: Option<u8>,
        /// Every S seconds of the run, log its late ticks and overruns (in all and since
        /// the last line; `-v` shows them): a long run's health as it goes.
        #[arg(long, value_name = "S")]
        summary_every: Option<f64>,
        /// Serve the run live over the Foxglove WebSocket protocol (every output port, and
        /// a scene-view's scene) on this address, 127.0.0.1:8765 when none is given. On the
        /// Sim clock the run is paced to real time so that there is something to watch.
        #[arg(long, value_name = "ADDR", num_args = 0..=1)]
        live: Option<Option<String>>,
        /// With --live on the Sim clock: pace the run to this multiple of real time.
        #[arg(long, value_name = "X", requires = "live")]
        live_speed: Option<f64>,
        /// With --live: serve each channel at most this often, Hz of the pipeline's clock
        /// (default 50; a browser plots a 1 kHz channel tens of seconds late). Recordings
        /// keep every sample.
        #[arg(long, value_name = "HZ", requires = "live")]
        live_rate: Option<f64>,
        /// Load these plugin libraries first (beside the file's `plugins:`).
        #[arg(long, value_name = "LIB")]
        load: Vec<PathBuf>,
        #[command(flatten)]
        zenoh: ZenohFlags,
    },
    /// Run a Zenoh router (what `rmw_zenohd` is to ROS 2): rmw_zenoh's nodes and supple's
    /// sessions meet through it. Runs until interrupted.
    Router {
        /// Endpoints to listen on (default `tcp/[::]:7447`, rmw_zenoh's).
        #[arg(long)]
        listen: Vec<String>,
        /// A Zenoh JSON5 configuration file; `--listen` applies over it.
        #[arg(long = "zenoh-config", visible_alias = "config")]
        config: Option<PathBuf>,
    },
    /// Check a pipeline without running it.
    Validate {
        /// The pipeline file (RON).
        file: PathBuf,
        /// Overrides, as for `run`.
        #[arg(long = "set", value_name = "NODE.PARAM=VALUE")]
        set: Vec<String>,
        /// Load these plugin libraries first (beside the file's `plugins:`).
        #[arg(long, value_name = "LIB")]
        load: Vec<PathBuf>,
    },
    /// Make things: `supple new plugin NAME --role estimator` writes a plugin crate that
    /// builds as it stands.
    New {
        #[command(subcommand)]
        command: NewCommand,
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
    /// TP-GMR: the outputs' mean and covariance for the frames of a new situation.
    Retrieve {
        /// The model (RON).
        #[arg(long)]
        model: PathBuf,
        /// The frames, a CSV file laid out as a demonstration's (t, A{j}_{r}_{c},
        /// b{j}_{r}, and xi_C for the input variables other than t).
        #[arg(long)]
        frames: PathBuf,
        /// The input variables, comma-separated: names in the model, xi_C or indices.
        #[arg(long, default_value = "t")]
        input: String,
        /// The trajectory (CSV: t, mean_<var>..., cov_<a>_<b>...).
        #[arg(long)]
        out: PathBuf,
    },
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
        /// Serve the recording over the Foxglove WebSocket protocol on this address
        /// (127.0.0.1:8765 when none is given), paced by its log times.
        #[arg(long, value_name = "ADDR", num_args = 0..=1, conflicts_with_all = ["summary", "topic"])]
        live: Option<Option<String>>,
        /// With --live: this multiple of the recording's speed.
        #[arg(long, value_name = "X", default_value_t = 1.0, requires = "live")]
        speed: f64,
    },
    /// Look at a running deployment over Zenoh: hosts, keys, messages, rates.
    Topic {
        #[command(subcommand)]
        command: TopicCommand,
    },
    /// The lab's devices simulated on the wire: a Motive server (NatNet) or a Net F/T
    /// sensor (RDT), driven by a recording or a built-in signal.
    Sim {
        #[command(subcommand)]
        command: SimCommand,
    },
    /// Check an OptiTrack setup: print Motive's frames, or decode saved datagrams.
    Natnet {
        #[command(subcommand)]
        command: NatNetCommand,
    },
    /// Check an ATI Net F/T: print its records, or tare it.
    Netft {
        #[command(subcommand)]
        command: NetFtCommand,
    },
    /// Calibrations of the lab.
    Calibrate {
        #[command(subcommand)]
        command: CalibrateCommand,
    },
    /// A lab's devices, named in its lab file (`pipelines/lab.ron`).
    Lab {
        #[command(subcommand)]
        command: LabCommand,
    },
    /// A lab's session of demonstrations, guided in the terminal: each demonstration of
    /// the plan prompted, recorded from the devices with the arm in gravity compensation,
    /// shown live, summarised, then kept, redone or discarded; at the end the fit and the
    /// report on what was kept.
    Teach {
        /// The lab file.
        lab: PathBuf,
        /// The session's folder: session.json, demos/, the model and the report.
        #[arg(long)]
        out: PathBuf,
        /// Go on with the session in --out where it stopped.
        #[arg(long)]
        resume: bool,
        /// The simulators stand in for the devices, driven by the simulated scene and
        /// teacher: the whole session on one machine.
        #[arg(long)]
        rehearse: bool,
        /// Do not check the devices first.
        #[arg(long)]
        no_check: bool,
    },
    /// The learned behaviour on the lab's arm, after a preflight: the devices, the model's
    /// stiffness against the arm's limits, the safe spring.
    Reproduce {
        /// The lab file.
        lab: PathBuf,
        /// The model (`fit/model-wls-higham.ron` of a session).
        #[arg(long)]
        model: PathBuf,
        /// Output folder (default: out/<lab name>-reproduce).
        #[arg(long)]
        out: Option<PathBuf>,
        /// The simulators stand in for the devices (the situation reproduced is the
        /// rehearsal scene's).
        #[arg(long)]
        rehearse: bool,
        /// With --rehearse: the scene's situation (default: the plan's first).
        #[arg(long)]
        situation: Option<String>,
        /// Serve the run live (Foxglove WebSocket) on this address, 127.0.0.1:8765 when none is given.
        #[arg(long, value_name = "ADDR", num_args = 0..=1)]
        live: Option<Option<String>>,
        /// Run for this long, s (default: the pipeline's own duration).
        #[arg(long)]
        duration: Option<f64>,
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

#[derive(Subcommand, Debug)]
pub(super) enum LabCommand {
    /// Each device of the lab reached and judged in a few seconds: a line each with its
    /// verdict, and what to do when it is wrong. Exit 0 only when none fails.
    Check {
        /// The lab file.
        lab: PathBuf,
        /// The simulators stand in for the devices (started here on the rehearsal's addresses).
        #[arg(long)]
        rehearse: bool,
        /// One JSON object: every verdict with its figures.
        #[arg(long)]
        json: bool,
        /// Where the session's recordings will go (for the free disk).
        #[arg(long, default_value = "out")]
        out: PathBuf,
    },
}

#[derive(Subcommand, Debug)]
pub(super) enum TopicCommand {
    /// The hosts alive, their nodes, and the keys they publish and subscribe to, with
    /// types; with `--ros2`, the ROS 2 graph's topics and types (`ros2 topic list -t`).
    List {
        #[command(flatten)]
        ros2: Ros2Flags,
        /// As JSON (one array of hosts).
        #[arg(long)]
        json: bool,
        /// How long to wait for the hosts' answers, s.
        #[arg(long, default_value_t = 1.0)]
        wait: f64,
        #[command(flatten)]
        zenoh: ZenohFlags,
    },
    /// Print the messages on a key expression (or, with `--ros2`, a ROS 2 topic such as
    /// `/policy/cmd`), decoded, as they arrive.
    Echo {
        /// The key expression, such as `supple/reproduce/policy/cmd` or `supple/**`.
        key_expr: String,
        #[command(flatten)]
        ros2: Ros2Flags,
        /// Stop after this many messages.
        #[arg(long)]
        count: Option<u64>,
        /// Stop after this many seconds.
        #[arg(long)]
        duration: Option<f64>,
        /// One JSON object a line: key, type, sequence, stamp, message.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        zenoh: ZenohFlags,
    },
    /// Rate, jitter and samples lost (by sequence number) per key.
    Hz {
        /// The key expression (or, with `--ros2`, a ROS 2 topic).
        key_expr: String,
        #[command(flatten)]
        ros2: Ros2Flags,
        /// How long to measure, s (after the settling time).
        #[arg(long, default_value_t = 5.0)]
        duration: f64,
        /// Samples in this first time are not counted, s: while this tool's session
        /// joins the hosts gossip tells of, Zenoh may drop a few samples to it.
        #[arg(long, default_value_t = 0.5)]
        settle: f64,
        /// As JSON (one array of keys).
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        zenoh: ZenohFlags,
    },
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

#[derive(Subcommand, Debug)]
pub(super) enum SimCommand {
    /// A simulated OptiTrack Motive: the handshake, model definitions and frames of NatNet
    /// 3.0–4.1, by multicast or unicast.
    NatnetServer(super::devices::NatNetServerFlags),
    /// A simulated ATI Net F/T: RDT start, stop, bias and counts, its sequence numbers, and
    /// its netftapi2.xml page.
    Netft(super::devices::NetFtSimFlags),
    /// A simulated KUKA KRC: FRI 1.x measurements every cycle, the LWR 4+ physics under
    /// the KRC's joint impedance controller, monitor and command mode.
    Krc(super::devices::KrcFlags),
}

#[derive(Subcommand, Debug)]
pub(super) enum NatNetCommand {
    /// Connect to Motive and print its frames, in its own units and axes.
    Listen(super::devices::NatNetListenFlags),
    /// Decode datagrams saved one a file (a server information first sets the version).
    Decode {
        /// The files, in order.
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// Read frames as this NatNet version (without a server information).
        #[arg(long)]
        version: Option<String>,
        /// One JSON object a message.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Subcommand, Debug)]
pub(super) enum NetFtCommand {
    /// Stream the sensor's records, in N and N·m.
    Stream(super::devices::NetFtStreamFlags),
    /// Set the sensor's software bias (tare) now.
    Bias {
        /// The sensor: host (port 49152) or host:port.
        #[arg(long)]
        sensor: String,
    },
}

#[derive(Subcommand, Debug)]
pub(super) enum CalibrateCommand {
    /// The motion-capture frame in the robot's base, from a marker held by the arm at
    /// several poses (one recording of the tool pose and the marker's mocap pose).
    Mocap(super::calibrate::MocapFlags),
}

/// What `supple new` makes.
#[derive(Subcommand, Debug)]
pub(super) enum NewCommand {
    /// A plugin crate: Cargo.toml (a cdylib on supple-plugin-api), a skeleton of the role
    /// with a unit test, a README.
    Plugin {
        /// The plugin's name (`my-estimator`: the crate `my-estimator`, the library
        /// `libmy_estimator.so`, the plugin `my-estimator`).
        name: String,
        /// What it is: estimator, processor, source or sink.
        #[arg(long, value_parser = ["estimator", "processor", "source", "sink"])]
        role: String,
        /// The folder to make it in (default: ./NAME); it must not exist or be empty.
        #[arg(long)]
        path: Option<PathBuf>,
        /// Depend on supple-plugin-api from this git repository (default: a path into the
        /// checkout this supple was built from).
        #[arg(long, value_name = "URL")]
        git: Option<String>,
        /// With --git: the commit, tag or branch to build against (`rev = "..."`).
        #[arg(long, value_name = "REV", requires = "git")]
        rev: Option<String>,
    },
}
