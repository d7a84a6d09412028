//! Node parameters: RON text handed in by the runtime, parsed into the node's own struct.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

/// One declared parameter, for validation messages and `supple plugins`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParamSpec {
    /// Field name in the `params: ( ... )` struct.
    pub name: String,
    /// The expected type, as a user reads it (`f64`, `[f64; 3]`, `Sine | Step`).
    pub ty: String,
    /// The default as RON text; `None` makes the parameter required.
    pub default: Option<String>,
    /// What it means, with its unit.
    pub doc: String,
}

impl ParamSpec {
    /// A required parameter.
    pub fn required(name: &str, ty: &str, doc: &str) -> Self {
        ParamSpec { name: name.into(), ty: ty.into(), default: None, doc: doc.into() }
    }
    /// An optional parameter with its default (RON text).
    pub fn optional(name: &str, ty: &str, default: &str, doc: &str) -> Self {
        ParamSpec { name: name.into(), ty: ty.into(), default: Some(default.into()), doc: doc.into() }
    }
}

/// A parameter struct declared with [`params`](crate::params): the list of its parameters,
/// made from the struct's fields (their names, types, defaults and doc comments).
pub trait DeclaredParams {
    /// The parameters, in the struct's order, for [`PluginInfo::params`](crate::PluginInfo).
    fn specs() -> Vec<ParamSpec>;
    /// Whether every listed default's RON text parses to the serde default the struct
    /// takes; the derive's unit test calls it. The error names the parameter.
    fn defaults_agree() -> Result<(), String>;
}

/// The parameters of one node: the RON text of its `params: ( ... )` value.
///
/// Keeping the text (not a parsed value) lets a parse error point at the line and column
/// in the user's pipeline file.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Params {
    text: String,
}

/// A parameter that does not fit the node's struct.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamError {
    /// What is wrong and what was expected.
    pub message: String,
    /// 1-based line and column within the parameter text, where known.
    pub position: Option<(usize, usize)>,
}

impl std::fmt::Display for ParamError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.position {
            Some((l, c)) => write!(f, "{} (parameters, line {l}, column {c})", self.message),
            None => f.write_str(&self.message),
        }
    }
}

impl std::error::Error for ParamError {}

impl ParamError {
    /// An error without a position.
    pub fn new(message: impl Into<String>) -> Self {
        ParamError { message: message.into(), position: None }
    }
}

impl Params {
    /// Parameters from RON text; an empty text means "no parameters", i.e. `()`.
    pub fn from_ron(text: impl Into<String>) -> Self {
        Params { text: text.into() }
    }
    /// The RON text.
    pub fn text(&self) -> &str {
        if self.text.trim().is_empty() {
            "()"
        } else {
            &self.text
        }
    }
    /// Parses the parameters into the node's own type (use `#[serde(deny_unknown_fields)]`
    /// so that a misspelt parameter is an error).
    pub fn parse<T: DeserializeOwned>(&self) -> Result<T, ParamError> {
        ron::Options::default()
            .with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME)
            .from_str::<T>(self.text())
            .map_err(|e| ParamError { message: e.code.to_string(), position: Some((e.span.start.line, e.span.start.col)) })
    }
}

/// For a fixed-size array of numbers in a parameter struct: `#[serde(deserialize_with =
/// "supple_plugin_api::numbers")]` reads it written as a list `[x, y, z]` (what a user
/// writes) or as RON's tuple `(x, y, z)` (what serde's arrays are by default), and says how
/// many numbers were expected when the count is wrong.
pub fn numbers<'de, D: serde::Deserializer<'de>, const N: usize>(d: D) -> Result<[f64; N], D::Error> {
    struct Numbers<const N: usize>;
    impl<'de, const N: usize> serde::de::Visitor<'de> for Numbers<N> {
        type Value = [f64; N];
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            write!(f, "a list of {N} numbers, [a, b, …]")
        }
        fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<[f64; N], A::Error> {
            let mut out = [0.0; N];
            for (i, v) in out.iter_mut().enumerate() {
                *v = seq.next_element()?.ok_or_else(|| serde::de::Error::invalid_length(i, &self))?;
            }
            if seq.next_element::<f64>()?.is_some() {
                return Err(serde::de::Error::invalid_length(N + 1, &self));
            }
            Ok(out)
        }
    }
    d.deserialize_any(Numbers::<N>)
}
