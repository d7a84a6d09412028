//! ROS 2 type descriptions and their hashes (REP 2011, `RIHS01`), computed from the
//! `.msg` texts supple carries for MCAP ([`crate::ros2msg_schema`]).
//!
//! A ROS 2 Iron-or-later node names each topic's type by this hash (rmw_zenoh puts it in
//! every data key and liveliness token), so supple computes the hash exactly as
//! `rosidl_generator_type_description` does:
//! - the type description holds the fields only (constants and comments are not part of
//!   it; default values are dropped before hashing), each field as `name` and a `type`
//!   of `type_id` (the `type_description_interfaces/msg/FieldType` numbering: a base id,
//!   +48 for a fixed array, +96 for a bounded and +144 for an unbounded sequence),
//!   `capacity`, `string_capacity` and `nested_type_name`;
//! - every type it references, directly or not, once, sorted by name;
//! - serialised as Python's `json.dumps(..., separators=(', ', ': '))` writes it, the keys
//!   in that order, then SHA-256 of the UTF-8 bytes, written `RIHS01_<64 hex>`.
//!
//! The parser takes the `.msg` grammar ROS 2 interface packages use: `TYPE NAME`, an
//! optional default value, `TYPE NAME=VALUE` constants, `T[]`, `T[N]`, `T[<=N]`,
//! `string<=N`, `pkg/Type` or a same-package `Type`, `#` comments. Its errors say which
//! line and what was expected.

use crate::MsgType;
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::sync::OnceLock;

/// A field's type in a type description (REP 2011).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FieldType {
    /// `type_description_interfaces/msg/FieldType` id.
    pub type_id: u8,
    /// Array size or sequence bound (0 for a single value or an unbounded sequence).
    pub capacity: u64,
    /// Bound of a bounded string (0 otherwise).
    pub string_capacity: u64,
    /// `pkg/msg/Type` of a nested type (empty for a primitive).
    pub nested_type_name: String,
}

/// One field of a type description.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Field {
    /// The field's name.
    pub name: String,
    /// Its type.
    pub ty: FieldType,
}

/// A message type's description: its name (`pkg/msg/Type`) and fields.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TypeDescription {
    /// `pkg/msg/Type`.
    pub type_name: String,
    /// The fields, in order.
    pub fields: Vec<Field>,
}

/// Why a `.msg` text does not describe a type.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MsgParseError {
    /// The type being read (`pkg/msg/Type`).
    pub type_name: String,
    /// 1-based line in its text (0: not about one line).
    pub line: usize,
    /// What was wrong and what was expected.
    pub message: String,
}

impl std::fmt::Display for MsgParseError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.line > 0 {
            write!(f, "{} line {}: {}", self.type_name, self.line, self.message)
        } else {
            write!(f, "{}: {}", self.type_name, self.message)
        }
    }
}

impl std::error::Error for MsgParseError {}

// FieldType ids (type_description_interfaces/msg/FieldType.msg)
const NESTED: u8 = 1;
const STRING: u8 = 17;
const WSTRING: u8 = 18;
const BOUNDED_STRING: u8 = 21;
const BOUNDED_WSTRING: u8 = 22;
const ARRAY: u8 = 48;
const BOUNDED_SEQUENCE: u8 = 96;
const UNBOUNDED_SEQUENCE: u8 = 144;

fn primitive_id(t: &str) -> Option<u8> {
    Some(match t {
        "int8" => 2,
        // `char` is an alias of uint8 in .msg files (rosidl_adapter maps it so)
        "uint8" | "char" => 3,
        "int16" => 4,
        "uint16" => 5,
        "int32" => 6,
        "uint32" => 7,
        "int64" => 8,
        "uint64" => 9,
        "float32" => 10,
        "float64" => 11,
        "bool" => 15,
        "byte" => 16,
        "string" => STRING,
        "wstring" => WSTRING,
        _ => return None,
    })
}

fn valid_identifier(s: &str) -> bool {
    let mut c = s.chars();
    c.next().is_some_and(|f| f.is_ascii_alphabetic()) && c.all(|ch| ch.is_ascii_alphanumeric() || ch == '_')
}

/// Reads a `.msg` text of type `type_name` (`pkg/msg/Type`) into its description.
pub fn parse_msg(type_name: &str, text: &str) -> Result<TypeDescription, MsgParseError> {
    let pkg = type_name.split('/').next().unwrap_or_default();
    let err = |line: usize, message: String| MsgParseError { type_name: type_name.to_string(), line, message };
    let mut fields: Vec<Field> = vec![];
    for (i, raw) in text.lines().enumerate() {
        let n = i + 1;
        let line = raw.split('#').next().unwrap_or_default().trim();
        if line.is_empty() {
            continue;
        }
        let (ty, rest) = line.split_once(char::is_whitespace).ok_or_else(|| err(n, format!("`{line}`: expected `TYPE NAME`")))?;
        let rest = rest.trim_start();
        // a constant (`NAME=VALUE`) is not part of the description
        let name_end = rest.find(|c: char| c.is_whitespace() || c == '=').unwrap_or(rest.len());
        let (name, after) = rest.split_at(name_end);
        if after.trim_start().starts_with('=') {
            continue;
        }
        if !valid_identifier(name) {
            return Err(err(n, format!("field name `{name}`: expected a letter then letters, digits or `_`")));
        }
        if fields.iter().any(|f| f.name == name) {
            return Err(err(n, format!("field `{name}` given twice")));
        }
        let ty = parse_type(pkg, ty).map_err(|m| err(n, m))?;
        fields.push(Field { name: name.to_string(), ty });
    }
    if fields.is_empty() {
        // rosidl gives an empty message one placeholder field
        fields.push(Field {
            name: "structure_needs_at_least_one_member".into(),
            ty: FieldType { type_id: 3, capacity: 0, string_capacity: 0, nested_type_name: String::new() },
        });
    }
    Ok(TypeDescription { type_name: type_name.to_string(), fields })
}

fn parse_type(pkg: &str, t: &str) -> Result<FieldType, String> {
    let number =
        |s: &str, what: &str| s.parse::<u64>().ok().filter(|&v| v > 0).ok_or_else(|| format!("`{t}`: {what} `{s}` is not a number > 0"));
    let (base, offset, capacity) = match t.find('[') {
        None => (t, 0, 0),
        Some(k) => {
            let inner = t[k + 1..].strip_suffix(']').ok_or_else(|| format!("`{t}`: expected `T[]`, `T[N]` or `T[<=N]`"))?;
            match inner {
                "" => (&t[..k], UNBOUNDED_SEQUENCE, 0),
                s if s.starts_with("<=") => (&t[..k], BOUNDED_SEQUENCE, number(&s[2..], "the bound")?),
                s => (&t[..k], ARRAY, number(s, "the size")?),
            }
        }
    };
    let (base_id, string_capacity, nested) = if let Some((s, bound)) = base.split_once("<=") {
        let id = match s {
            "string" => BOUNDED_STRING,
            "wstring" => BOUNDED_WSTRING,
            _ => return Err(format!("`{t}`: only `string` and `wstring` take a bound `<=N`")),
        };
        (id, number(bound, "the string bound")?, String::new())
    } else if let Some(id) = primitive_id(base) {
        (id, 0, String::new())
    } else {
        let (p, name) = match base.split('/').collect::<Vec<_>>()[..] {
            [name] if name == "Header" => ("std_msgs", name),
            [name] => (pkg, name),
            [p, name] => (p, name),
            [p, "msg", name] => (p, name),
            _ => return Err(format!("type `{base}`: expected a primitive, `Type` or `pkg/Type`")),
        };
        if !valid_identifier(name) || !valid_identifier(p) {
            return Err(format!("type `{base}`: expected a primitive, `Type` or `pkg/Type`"));
        }
        (NESTED, 0, format!("{p}/msg/{name}"))
    };
    Ok(FieldType { type_id: base_id + offset, capacity, string_capacity, nested_type_name: nested })
}

/// The description of `type_name` and every type it references (once, sorted by name),
/// each looked up by `pkg/msg/Type` in `texts`.
pub fn describe(type_name: &str, texts: &dyn Fn(&str) -> Option<String>) -> Result<(TypeDescription, Vec<TypeDescription>), MsgParseError> {
    let missing = |t: &str, by: &str| MsgParseError {
        type_name: by.to_string(),
        line: 0,
        message: format!("references `{t}`, whose definition is not known"),
    };
    let main = parse_msg(type_name, &texts(type_name).ok_or_else(|| missing(type_name, type_name))?)?;
    let mut referenced: BTreeMap<String, TypeDescription> = BTreeMap::new();
    let mut todo: Vec<(String, String)> = nested_of(&main);
    while let Some((t, by)) = todo.pop() {
        if referenced.contains_key(&t) {
            continue;
        }
        let d = parse_msg(&t, &texts(&t).ok_or_else(|| missing(&t, &by))?)?;
        todo.extend(nested_of(&d));
        referenced.insert(t, d);
    }
    Ok((main, referenced.into_values().collect()))
}

fn nested_of(d: &TypeDescription) -> Vec<(String, String)> {
    d.fields.iter().filter(|f| !f.ty.nested_type_name.is_empty()).map(|f| (f.ty.nested_type_name.clone(), d.type_name.clone())).collect()
}

fn json_string(out: &mut String, s: &str) {
    // Python's json.dumps with ensure_ascii=True
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            c if (c as u32) < 0x20 || (c as u32) > 0x7e => {
                let mut buf = [0u16; 2];
                for u in c.encode_utf16(&mut buf) {
                    let _ = write!(out, "\\u{u:04x}");
                }
            }
            c => out.push(c),
        }
    }
    out.push('"');
}

fn json_description(out: &mut String, d: &TypeDescription) {
    out.push_str("{\"type_name\": ");
    json_string(out, &d.type_name);
    out.push_str(", \"fields\": [");
    for (i, f) in d.fields.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        out.push_str("{\"name\": ");
        json_string(out, &f.name);
        let _ = write!(
            out,
            ", \"type\": {{\"type_id\": {}, \"capacity\": {}, \"string_capacity\": {}, \"nested_type_name\": ",
            f.ty.type_id, f.ty.capacity, f.ty.string_capacity
        );
        json_string(out, &f.ty.nested_type_name);
        out.push_str("}}");
    }
    out.push_str("]}");
}

/// The JSON that is hashed: the description and its referenced types, default values
/// left out, as rosidl serialises it.
pub fn hashable_json(main: &TypeDescription, referenced: &[TypeDescription]) -> String {
    let mut out = String::from("{\"type_description\": ");
    json_description(&mut out, main);
    out.push_str(", \"referenced_type_descriptions\": [");
    for (i, d) in referenced.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        json_description(&mut out, d);
    }
    out.push_str("]}");
    out
}

/// `RIHS01_<64 hex>` of a type description and its referenced types.
pub fn rihs01(main: &TypeDescription, referenced: &[TypeDescription]) -> String {
    let digest = Sha256::digest(hashable_json(main, referenced).as_bytes());
    let mut s = String::with_capacity(71);
    s.push_str("RIHS01_");
    for b in digest {
        let _ = write!(s, "{b:02x}");
    }
    s
}

/// The `.msg` text of every type supple's messages use, by `pkg/msg/Type`.
pub fn known_msg_text(type_name: &str) -> Option<String> {
    crate::schema::msg_text(type_name).map(str::to_string)
}

impl MsgType {
    /// The REP 2011 type hash, `RIHS01_<64 hex>` (computed once, from the `.msg` texts).
    pub fn type_hash(self) -> &'static str {
        static HASHES: OnceLock<Vec<String>> = OnceLock::new();
        let all = HASHES.get_or_init(|| {
            MsgType::ALL
                .iter()
                .map(|t| {
                    // supple's own texts: a failure is a bug here, caught by the tests
                    let (main, refs) = describe(t.ros_name(), &known_msg_text).expect("supple's .msg texts parse");
                    rihs01(&main, &refs)
                })
                .collect()
        });
        &all[self as usize]
    }

    /// The type's name as DDS and rmw_zenoh write it, e.g.
    /// `geometry_msgs::msg::dds_::PoseStamped_`.
    pub fn dds_name(self) -> String {
        dds_name(self.ros_name())
    }
}

/// `pkg/msg/Type` as DDS names it: `pkg::msg::dds_::Type_`.
pub fn dds_name(ros_name: &str) -> String {
    match ros_name.rsplit_once('/') {
        Some((ns, t)) => format!("{}::dds_::{t}_", ns.replace('/', "::")),
        None => format!("{ros_name}_"),
    }
}

/// The ROS name (`pkg/msg/Type`) of a DDS type name (`pkg::msg::dds_::Type_`), if it is one.
pub fn ros_name_of_dds(dds: &str) -> Option<String> {
    let (ns, t) = dds.rsplit_once("::dds_::")?;
    let t = t.strip_suffix('_')?;
    if ns.is_empty() || t.is_empty() {
        return None;
    }
    Some(format!("{}/{t}", ns.replace("::", "/")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn standard_types_hash_to_the_published_jazzy_values() {
        // from `ros2 interface show --hash` on Jazzy, as the issue quotes them
        assert_eq!(MsgType::WrenchStamped.type_hash(), "RIHS01_8dc3deaf06b2ab281f9f9a742a8961c328ca7cec16e3fd6586d3a5c83fa78f77");
        assert_eq!(MsgType::PoseStamped.type_hash(), "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8");
        assert_eq!(MsgType::JointState.type_hash(), "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e");
    }

    #[test]
    fn the_impedance_description_lists_its_fields_and_references() {
        let (main, refs) = describe("supple_msgs/msg/Impedance", &known_msg_text).unwrap();
        let names: Vec<&str> = main.fields.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, ["header", "stiffness", "damping", "force", "activations", "safe_mode"]);
        assert_eq!(main.fields[1].ty, FieldType { type_id: 11 + ARRAY, capacity: 9, string_capacity: 0, nested_type_name: String::new() });
        assert_eq!(main.fields[4].ty.type_id, 11 + UNBOUNDED_SEQUENCE);
        assert_eq!(main.fields[5].ty.type_id, 15);
        let r: Vec<&str> = refs.iter().map(|d| d.type_name.as_str()).collect();
        assert_eq!(r, ["builtin_interfaces/msg/Time", "geometry_msgs/msg/Vector3", "std_msgs/msg/Header"]);
        assert!(MsgType::Impedance.type_hash().starts_with("RIHS01_") && MsgType::Impedance.type_hash().len() == 71);
    }

    #[test]
    fn the_grammar_takes_bounds_constants_and_defaults() {
        let d = parse_msg("p/msg/T", "int32 A=3 # a constant\nstring<=8 s\nfloat32[<=4] b\nuint8[3] c 0\nOther o\nq/Thing t\nchar ch\n")
            .unwrap();
        let ids: Vec<(u8, u64, u64)> = d.fields.iter().map(|f| (f.ty.type_id, f.ty.capacity, f.ty.string_capacity)).collect();
        assert_eq!(ids, [(21, 0, 8), (10 + 96, 4, 0), (3 + 48, 3, 0), (1, 0, 0), (1, 0, 0), (3, 0, 0)]);
        assert_eq!(d.fields[3].ty.nested_type_name, "p/msg/Other");
        assert_eq!(d.fields[4].ty.nested_type_name, "q/msg/Thing");
    }

    #[test]
    fn a_bad_msg_text_says_which_line() {
        let e = parse_msg("p/msg/T", "int32 a\nfloat64[x] b\n").unwrap_err();
        assert_eq!((e.line, e.type_name.as_str()), (2, "p/msg/T"));
        assert!(e.message.contains("the size `x`"), "{e}");
        let e = parse_msg("p/msg/T", "int32 a\nint32 a\n").unwrap_err();
        assert!(e.to_string().contains("line 2: field `a` given twice"), "{e}");
        let e = parse_msg("p/msg/T", "lonely\n").unwrap_err();
        assert!(e.message.contains("expected `TYPE NAME`"), "{e}");
        let e = describe("p/msg/T", &|t: &str| (t == "p/msg/T").then(|| "Missing m\n".to_string())).unwrap_err();
        assert!(e.to_string().contains("references `p/msg/Missing`"), "{e}");
    }

    #[test]
    fn dds_names_go_both_ways() {
        assert_eq!(MsgType::PoseStamped.dds_name(), "geometry_msgs::msg::dds_::PoseStamped_");
        assert_eq!(ros_name_of_dds("geometry_msgs::msg::dds_::PoseStamped_").as_deref(), Some("geometry_msgs/msg/PoseStamped"));
        assert_eq!(ros_name_of_dds("nonsense"), None);
    }
}
