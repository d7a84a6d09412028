//! `record`: writes each new message on its inputs to an MCAP file, or a CSV table
//! ([`supple_recording::CsvRecorder`]), in the run's output folder, by the file's extension. The
//! pipeline's `recordings: [...]` are recorders of this kind.

use serde::Deserialize;
use supple_msgs::MsgType;
use supple_plugin_api::*;
use supple_recording::{Backpressure, Compression, CsvRecorder, McapRecorder, RecordingError};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RecordInput {
    port: String,
    ty: MsgType,
    #[serde(default)]
    topic: Option<String>,
}

#[supple_plugin_api::params]
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RecordParams {
    /// an .mcap or .csv file, relative to the run's output folder
    file: String,
    /// one input port per recorded stream; topic defaults to /<node>/<port>
    #[param(ty = "[(port: String, ty: MsgType, topic: Option<String>)]")]
    inputs: Vec<RecordInput>,
    /// an MCAP file's chunks (None: Zstd; a CSV table is never compressed)
    #[param(default, ty = "Option<None | Lz4 | Zstd>")]
    compression: Option<Compression>,
}

/// The `record` plugin.
pub struct RecordPlugin;

impl RecordPlugin {
    /// The parameters of a recorder of these topics (port `inN` records topic N).
    pub fn params_for(file: &str, topics: &[(String, MsgType)], compression: Option<Compression>) -> Params {
        let inputs: Vec<String> = topics
            .iter()
            .enumerate()
            .map(|(k, (t, ty))| format!("(port: \"in{k}\", ty: {}, topic: Some({t:?}))", ty.short_name()))
            .collect();
        let compression = compression.map(|c| format!(", compression: Some({})", c.name())).unwrap_or_default();
        Params::from_ron(format!("(file: {file:?}, inputs: [{}]{compression})", inputs.join(", ")))
    }
}

fn parse(params: &Params) -> Result<RecordParams, ParamError> {
    let p: RecordParams = params.parse()?;
    if !(p.file.ends_with(".mcap") || p.file.ends_with(".csv")) || p.file.len() < 5 {
        return Err(ParamError::new(format!("file `{}`: expected a file name ending in `.mcap` or `.csv`", p.file)));
    }
    if p.file.ends_with(".csv") && p.compression.is_some_and(|c| c != Compression::None) {
        return Err(ParamError::new(format!("file `{}`: a CSV table is not compressed; compression is for .mcap files", p.file)));
    }
    if p.file.ends_with(".csv") {
        if let Some(i) = p.inputs.iter().find(|i| !supple_recording::tabular(i.ty)) {
            return Err(ParamError::new(format!(
                "file `{}`: {} carries {}, which is no row of numbers; record it to an .mcap file",
                p.file,
                i.topic.as_deref().unwrap_or(&i.port),
                i.ty.ros_name()
            )));
        }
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
            doc: "records its inputs to an MCAP file (ros2msg schemas, CDR) or a CSV table in the output folder".into(),
            params: RecordParams::specs(),
        }
    }
    fn ports(&self, params: &Params) -> Result<Ports, ParamError> {
        let p = parse(params)?;
        Ok(Ports { inputs: p.inputs.iter().map(|i| Port::new(&i.port, i.ty, "recorded")).collect(), outputs: vec![] })
    }
    fn create_node(&self, params: &Params, ctx: &NodeContext) -> Result<Box<dyn Node>, NodeError> {
        let p = parse(params)?;
        let topics: Vec<(String, MsgType)> =
            p.inputs.iter().map(|i| (i.topic.clone().unwrap_or_else(|| format!("/{}/{}", ctx.name, i.port)), i.ty)).collect();
        Ok(Box::new(Record {
            path: ctx.out_dir.join(&p.file),
            topics,
            compression: p.compression.unwrap_or_default(),
            rec: None,
            dropped: 0,
        }))
    }
}

enum Recorder {
    // boxed, both: their sizes differ widely, and each is made once, at start
    Mcap(Box<McapRecorder>),
    Csv(Box<CsvRecorder>),
}

struct Record {
    path: std::path::PathBuf,
    compression: Compression,
    topics: Vec<(String, MsgType)>,
    rec: Option<Recorder>,
    dropped: u64,
}

impl Node for Record {
    fn start(&mut self, ctx: &NodeContext) -> Result<(), NodeError> {
        let csv = self.path.extension().is_some_and(|e| e == "csv");
        let e = |e: RecordingError| NodeError::new(e.to_string());
        // The sim clock waits for the disk (every message kept, the same bytes each run);
        // the wall clock never does: a message the writer cannot take is dropped, counted.
        let mode = match ctx.clock {
            ClockKind::Sim => Backpressure::Block,
            ClockKind::Wall => Backpressure::Drop,
        };
        self.rec = Some(if csv {
            Recorder::Csv(Box::new(CsvRecorder::create(&self.path, &self.topics, mode).map_err(e)?))
        } else {
            Recorder::Mcap(Box::new(McapRecorder::create_compressed(&self.path, &self.topics, mode, self.compression).map_err(e)?))
        });
        Ok(())
    }
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<(), NodeError> {
        let rec = self.rec.as_mut().ok_or("recorder not started")?;
        let e = |e: RecordingError| NodeError::new(e.to_string());
        let t = io.now.as_nanos().max(0);
        for k in 0..self.topics.len() {
            if io.is_fresh(k) {
                if let Some(m) = io.input_msg(k) {
                    match rec {
                        Recorder::Mcap(r) => r.write(k, m, t as u64).map_err(e)?,
                        Recorder::Csv(r) => r.write(k, m).map_err(e)?,
                    }
                }
            }
        }
        // the step's messages cross to the writer thread (MCAP) or become a row (CSV)
        match rec {
            Recorder::Mcap(r) => r.end_step().map_err(e)?,
            Recorder::Csv(r) => r.end_step(t).map_err(e)?,
        }
        Ok(())
    }
    fn stop(&mut self) -> Result<(), NodeError> {
        let e = |e: RecordingError| NodeError::new(e.to_string());
        let dropped = match self.rec.take() {
            Some(Recorder::Mcap(mut r)) => {
                r.finish().map_err(e)?;
                r.dropped()
            }
            Some(Recorder::Csv(mut r)) => {
                r.finish().map_err(e)?;
                r.dropped()
            }
            None => 0,
        };
        if dropped > 0 {
            tracing::warn!("recording {}: {dropped} messages dropped (the disk did not keep up)", self.path.display());
        }
        self.dropped = dropped;
        Ok(())
    }
    fn counters(&self) -> Vec<(String, u64)> {
        vec![("dropped".into(), self.dropped)]
    }
}
