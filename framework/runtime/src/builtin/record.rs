//! `record`: writes each new message on its inputs to an MCAP file in the run's output
//! folder. The pipeline's `recordings: [...]` are recorders of this kind.

use crate::mcap_io::McapRecorder;
use serde::Deserialize;
use supple_msgs::MsgType;
use supple_plugin_api::*;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RecordInput {
    port: String,
    ty: MsgType,
    #[serde(default)]
    topic: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RecordParams {
    file: String,
    inputs: Vec<RecordInput>,
}

/// The `record` plugin.
pub struct RecordPlugin;

impl RecordPlugin {
    /// The parameters of a recorder of these topics (port `inN` records topic N).
    pub fn params_for(file: &str, topics: &[(String, MsgType)]) -> Params {
        let inputs: Vec<String> = topics
            .iter()
            .enumerate()
            .map(|(k, (t, ty))| format!("(port: \"in{k}\", ty: {}, topic: Some({t:?}))", ty.short_name()))
            .collect();
        Params::from_ron(format!("(file: {file:?}, inputs: [{}])", inputs.join(", ")))
    }
}

fn parse(params: &Params) -> Result<RecordParams, ParamError> {
    let p: RecordParams = params.parse()?;
    if p.file.is_empty() {
        return Err(ParamError::new("file is empty; expected a file name like `demo.mcap`"));
    }
    for (k, i) in p.inputs.iter().enumerate() {
        if p.inputs[..k].iter().any(|j| j.port == i.port) {
            return Err(ParamError::new(format!("input port `{}` is declared twice", i.port)));
        }
    }
    Ok(p)
}

impl Plugin for RecordPlugin {
    fn info(&self) -> PluginInfo {
        PluginInfo {
            name: "record".into(),
            role: Role::Sink,
            doc: "records its inputs to an MCAP file (ros2msg schemas, CDR) in the output folder".into(),
            params: vec![
                ParamSpec::required("file", "String", "MCAP file, relative to the run's output folder"),
                ParamSpec::required(
                    "inputs",
                    "[(port: String, ty: MsgType, topic: Option<String>)]",
                    "one input port per recorded stream; topic defaults to /<node>/<port>",
                ),
            ],
        }
    }
    fn ports(&self, params: &Params) -> Result<Ports, ParamError> {
        let p = parse(params)?;
        Ok(Ports {
            inputs: p.inputs.iter().map(|i| Port::new(&i.port, i.ty, "recorded")).collect(),
            outputs: vec![],
        })
    }
    fn create_node(&self, params: &Params, ctx: &NodeContext) -> Result<Box<dyn Node>, NodeError> {
        let p = parse(params)?;
        let topics: Vec<(String, MsgType)> = p
            .inputs
            .iter()
            .map(|i| (i.topic.clone().unwrap_or_else(|| format!("/{}/{}", ctx.name, i.port)), i.ty))
            .collect();
        Ok(Box::new(Record { path: ctx.out_dir.join(&p.file), topics, rec: None }))
    }
}

struct Record {
    path: std::path::PathBuf,
    topics: Vec<(String, MsgType)>,
    rec: Option<McapRecorder>,
}

impl Node for Record {
    fn start(&mut self, _ctx: &NodeContext) -> Result<(), NodeError> {
        self.rec = Some(McapRecorder::create(&self.path, &self.topics).map_err(|e| NodeError::new(e.to_string()))?);
        Ok(())
    }
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<(), NodeError> {
        let rec = self.rec.as_mut().ok_or("recorder not started")?;
        let t = io.now.as_nanos().max(0) as u64;
        for k in 0..self.topics.len() {
            if io.is_fresh(k) {
                if let Some(m) = io.input_msg(k) {
                    rec.write(k, m, t).map_err(|e| NodeError::new(e.to_string()))?;
                }
            }
        }
        Ok(())
    }
    fn stop(&mut self) -> Result<(), NodeError> {
        if let Some(mut r) = self.rec.take() {
            r.finish().map_err(|e| NodeError::new(e.to_string()))?;
        }
        Ok(())
    }
}
