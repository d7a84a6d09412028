//! The flag groups that every networked subcommand shares (`run --host`, `topic`, `sim
//! krc`): how a Zenoh session is set up, and the ROS 2 view of the graph. Their own module
//! so that the subcommands and the command line's grammar (`args.rs`) both take them
//! without depending on each other.

use std::path::PathBuf;

/// How a host's Zenoh session is set up (with `--host`, and for `supple topic`); over the
/// pipeline file's `hosts` entry for that host.
#[derive(clap::Args, Debug, Clone, Default)]
pub(super) struct ZenohFlags {
    /// A Zenoh endpoint to connect to, such as `tcp/192.168.1.10:7447` (repeatable).
    #[arg(long)]
    pub(super) connect: Vec<String>,
    /// A Zenoh endpoint to listen on, such as `tcp/0.0.0.0:7447` (repeatable).
    #[arg(long)]
    pub(super) listen: Vec<String>,
    /// A Zenoh JSON5 configuration file (TLS, user/password, ...); the flags apply over it.
    #[arg(long = "zenoh-config", visible_alias = "config")]
    pub(super) config: Option<PathBuf>,
    /// `peer` (default) or `client`.
    #[arg(long = "zenoh-mode")]
    pub(super) mode: Option<String>,
    /// Find peers by multicast scouting (off by default).
    #[arg(long)]
    pub(super) multicast_scouting: bool,
    /// Wait at most this long, s, for the `--connect` endpoints when opening the session
    /// (30 for `run`, 5 for `topic`); then, or when refused (a wrong user or password),
    /// exit with code 1.
    #[arg(long, value_name = "S")]
    pub(super) connect_timeout: Option<f64>,
}

impl ZenohFlags {
    /// Whether any of these flags was given (they set up a Zenoh session, which a build
    /// without the `distributed` part cannot open).
    pub(super) fn is_set(&self) -> bool {
        !self.connect.is_empty()
            || !self.listen.is_empty()
            || self.config.is_some()
            || self.mode.is_some()
            || self.multicast_scouting
            || self.connect_timeout.is_some()
    }

    /// The session options: the pipeline file's settings for the host (if any), with
    /// these flags over them (a list given here replaces the file's). `autoconnect`:
    /// connect to the hosts gossip tells of (the tools do; a host does not).
    #[cfg(feature = "distributed")]
    pub(super) fn options_for(
        &self,
        decl: Option<&supple_runtime::pipeline::HostDecl>,
        connect_timeout_s: f64,
        autoconnect: bool,
    ) -> supple_zenoh::ZenohOptions {
        let d = decl.cloned().unwrap_or_default();
        let pick = |flag: &Vec<String>, file: Vec<String>| if flag.is_empty() { file } else { flag.clone() };
        supple_zenoh::ZenohOptions {
            config_file: self.config.clone().or(d.config),
            mode: self.mode.clone().or(d.mode),
            connect: pick(&self.connect, d.connect),
            listen: pick(&self.listen, d.listen),
            multicast_scouting: self.multicast_scouting || d.multicast_scouting.unwrap_or(false),
            connect_timeout_s: Some(self.connect_timeout.unwrap_or(connect_timeout_s)),
            autoconnect,
            // a host's session sets its UDP links (`network::open_host`)
            udp_links: false,
        }
    }
}

/// `supple topic`'s view of the ROS 2 graph.
#[derive(clap::Args, Debug, Clone, Default)]
pub(super) struct Ros2Flags {
    /// Topics are ROS 2 topics (rmw_zenoh's format), named as ROS names them.
    #[arg(long)]
    pub(super) ros2: bool,
    /// The ROS domain (default: `ROS_DOMAIN_ID`, else 0).
    #[arg(long, value_name = "N")]
    pub(super) ros2_domain: Option<u32>,
}
