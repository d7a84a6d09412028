//! A plugin: a named factory of nodes or estimators, with its role, ports and parameters.

use crate::estimator::Estimator;
use crate::node::{Node, NodeContext, NodeError, Port};
use crate::params::{ParamError, ParamSpec, Params};
use serde::{Deserialize, Serialize};

/// What a plugin is for (DESIGN.md, "Plugins").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Role {
    /// Produces messages (motion capture, F/T sensor, a scene, a replay).
    Source,
    /// Turns messages into messages (the policy, filters).
    Processor,
    /// Consumes messages (a robot, a recorder, a printer).
    Sink,
    /// Offline: demonstration data of one component → its stiffness matrix.
    Estimator,
}

impl Role {
    /// Every role, in ABI bit order.
    pub const ALL: [Role; 4] = [Role::Source, Role::Processor, Role::Sink, Role::Estimator];
    /// The role's bit in [`crate::abi::PluginDeclaration::roles`].
    pub const fn bit(self) -> u32 {
        1 << (self as u32)
    }
    /// Lower-case name, as listed by `supple plugins`.
    pub fn name(self) -> &'static str {
        match self {
            Role::Source => "source",
            Role::Processor => "processor",
            Role::Sink => "sink",
            Role::Estimator => "estimator",
        }
    }
    /// True for the roles whose plugins make nodes.
    pub fn makes_nodes(self) -> bool {
        !matches!(self, Role::Estimator)
    }
    /// The roles in a bit mask, and the bits that name no role.
    pub fn from_bits(bits: u32) -> (Vec<Role>, u32) {
        let roles: Vec<Role> = Role::ALL.into_iter().filter(|r| bits & r.bit() != 0).collect();
        let known = Role::ALL.iter().fold(0, |m, r| m | r.bit());
        (roles, bits & !known)
    }
}

impl std::fmt::Display for Role {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The static description of a plugin.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PluginInfo {
    /// The name a pipeline uses in `plugin: "..."`.
    pub name: String,
    /// What it is for.
    pub role: Role,
    /// One line on what it does.
    pub doc: String,
    /// Its parameters.
    pub params: Vec<ParamSpec>,
}

/// The typed ports of a node, as its parameters define them.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Ports {
    /// Input ports, in index order.
    pub inputs: Vec<Port>,
    /// Output ports, in index order.
    pub outputs: Vec<Port>,
}

/// A named factory of nodes (sources, processors, sinks) or estimators.
///
/// `ports` is asked before anything runs, so the runtime can check every link; it may
/// depend on the parameters (a recorder has one input per recorded port).
pub trait Plugin: Send + Sync {
    /// Name, role, documentation and parameters.
    fn info(&self) -> PluginInfo;
    /// The ports a node made with these parameters has. Estimators have none.
    fn ports(&self, params: &Params) -> Result<Ports, ParamError> {
        let _ = params;
        Ok(Ports::default())
    }
    /// Makes a node. Only called for source, processor and sink plugins.
    fn create_node(&self, params: &Params, ctx: &NodeContext) -> Result<Box<dyn Node>, NodeError> {
        let _ = (params, ctx);
        Err(NodeError::new(format!("plugin `{}` does not make nodes", self.info().name)))
    }
    /// Makes an estimator. Only called for estimator plugins.
    fn create_estimator(&self, params: &Params) -> Result<Box<dyn Estimator>, NodeError> {
        let _ = params;
        Err(NodeError::new(format!("plugin `{}` is not an estimator", self.info().name)))
    }
}
