//! A small RON reader that keeps the byte span of every value, so that a validation error
//! can underline the exact text it is about. The syntax itself is first checked by the
//! `ron` crate (its errors carry line and column); this reader only adds the spans.

use std::ops::Range;

/// A byte range in the source.
pub type Span = Range<usize>;

/// A RON value with its span.
#[derive(Clone, Debug, PartialEq)]
pub struct SValue {
    /// Where it stands in the source.
    pub span: Span,
    /// What it is.
    pub kind: SKind,
}

/// The kinds of RON values.
#[derive(Clone, Debug, PartialEq)]
pub enum SKind {
    /// A string (escapes resolved).
    Str(String),
    /// A number, with its text.
    Num(f64, String),
    /// `true` or `false`.
    Bool(bool),
    /// A char literal.
    Char(char),
    /// A bare identifier: a unit struct, a unit enum variant, `None`.
    Ident(String),
    /// `Name(field: value, ...)` or `(field: value, ...)`.
    Struct {
        /// The optional name and its span.
        name: Option<(String, Span)>,
        /// Fields: name, name span, value.
        fields: Vec<(String, Span, SValue)>,
    },
    /// `Name(value, ...)` or `(value, ...)`, including `Some(x)`.
    Tuple {
        /// The optional name and its span.
        name: Option<(String, Span)>,
        /// The elements.
        items: Vec<SValue>,
    },
    /// `[value, ...]`.
    List(Vec<SValue>),
    /// `{key: value, ...}`.
    Map(Vec<(SValue, SValue)>),
}

impl SValue {
    /// A field of a struct value.
    pub fn field(&self, name: &str) -> Option<&(String, Span, SValue)> {
        match &self.kind {
            SKind::Struct { fields, .. } => fields.iter().find(|f| f.0 == name),
            _ => None,
        }
    }
    /// The string, if it is one.
    pub fn as_str(&self) -> Option<&str> {
        match &self.kind {
            SKind::Str(s) => Some(s),
            _ => None,
        }
    }
    /// The number, if it is one.
    pub fn as_f64(&self) -> Option<f64> {
        match &self.kind {
            SKind::Num(v, _) => Some(*v),
            _ => None,
        }
    }
    /// The number as a whole number ≥ 0, exactly: from its text when that is decimal or
    /// hexadecimal digits (with `_` separators), else
    /// from its value when that is whole and below 2^53 (`7.0`, `1e3`). Seeds need every
    /// bit of a u64, which an f64 does not hold.
    pub fn as_u64(&self) -> Option<u64> {
        let SKind::Num(v, text) = &self.kind else { return None };
        let clean: String = text.chars().filter(|&c| c != '_').collect();
        let clean = clean.strip_prefix('+').unwrap_or(&clean);
        let exact = if let Some(h) = clean.strip_prefix("0x") {
            u64::from_str_radix(h, 16).ok()
        } else if !clean.is_empty() && clean.bytes().all(|c| c.is_ascii_digit()) {
            clean.parse::<u64>().ok()
        } else {
            None
        };
        exact.or_else(|| (*v >= 0.0 && v.fract() == 0.0 && *v < 9_007_199_254_740_992.0).then_some(*v as u64))
    }
    /// The struct or tuple name (`Sim` in `Sim(rate_hz: 1000)`), or the identifier.
    pub fn name(&self) -> Option<&str> {
        match &self.kind {
            SKind::Struct { name: Some((n, _)), .. } | SKind::Tuple { name: Some((n, _)), .. } => Some(n),
            SKind::Ident(n) => Some(n),
            _ => None,
        }
    }
    /// A short description of the kind, for "expected X, found Y" messages.
    pub fn describe(&self) -> &'static str {
        match &self.kind {
            SKind::Str(_) => "a string",
            SKind::Num(..) => "a number",
            SKind::Bool(_) => "a bool",
            SKind::Char(_) => "a char",
            SKind::Ident(_) => "an identifier",
            SKind::Struct { .. } => "a struct",
            SKind::Tuple { .. } => "a tuple",
            SKind::List(_) => "a list",
            SKind::Map(_) => "a map",
        }
    }
}

/// A syntax error of this reader (the `ron` crate reports most before we get here).
#[derive(Clone, Debug, PartialEq)]
pub struct SyntaxError {
    /// Where.
    pub at: usize,
    /// What was expected.
    pub message: String,
}

struct P<'a> {
    s: &'a str,
    b: &'a [u8],
    i: usize,
}

/// Reads one RON value (after optional `#![enable(..)]` attributes) from `src`.
pub fn parse(src: &str) -> Result<SValue, SyntaxError> {
    let mut p = P { s: src, b: src.as_bytes(), i: 0 };
    p.ws()?;
    while p.b[p.i..].starts_with(b"#![") {
        match src[p.i..].find(']') {
            Some(k) => p.i += k + 1,
            None => return Err(p.err("expected `]` closing the attribute")),
        }
        p.ws()?;
    }
    let v = p.value()?;
    p.ws()?;
    if p.i != p.b.len() {
        return Err(p.err("expected the end of the file after the value"));
    }
    Ok(v)
}

impl<'a> P<'a> {
    fn err(&self, m: &str) -> SyntaxError {
        SyntaxError { at: self.i, message: m.into() }
    }
    fn peek(&self) -> Option<u8> {
        self.b.get(self.i).copied()
    }
    fn ws(&mut self) -> Result<(), SyntaxError> {
        loop {
            match self.peek() {
                Some(c) if c.is_ascii_whitespace() => self.i += 1,
                Some(b'/') if self.b.get(self.i + 1) == Some(&b'/') => {
                    while let Some(c) = self.peek() {
                        if c == b'\n' {
                            break;
                        }
                        self.i += 1;
                    }
                }
                Some(b'/') if self.b.get(self.i + 1) == Some(&b'*') => {
                    let mut depth = 0usize;
                    loop {
                        if self.b[self.i..].starts_with(b"/*") {
                            depth += 1;
                            self.i += 2;
                        } else if self.b[self.i..].starts_with(b"*/") {
                            depth -= 1;
                            self.i += 2;
                            if depth == 0 {
                                break;
                            }
                        } else if self.i >= self.b.len() {
                            return Err(self.err("expected `*/` closing the comment"));
                        } else {
                            self.i += 1;
                        }
                    }
                }
                _ => return Ok(()),
            }
        }
    }
    fn ident(&mut self) -> Option<(String, Span)> {
        let start = self.i;
        if self.b[self.i..].starts_with(b"r#") {
            self.i += 2;
        }
        while let Some(c) = self.peek() {
            if c.is_ascii_alphanumeric() || c == b'_' {
                self.i += 1;
            } else {
                break;
            }
        }
        if self.i == start || self.b[start].is_ascii_digit() {
            self.i = start;
            return None;
        }
        let text = self.s[start..self.i].trim_start_matches("r#").to_string();
        Some((text, start..self.i))
    }
    fn value(&mut self) -> Result<SValue, SyntaxError> {
        self.ws()?;
        let start = self.i;
        let c = self.peek().ok_or_else(|| self.err("expected a value"))?;
        let kind = match c {
            b'"' => SKind::Str(self.string()?),
            b'r' if matches!(self.b.get(self.i + 1), Some(b'"') | Some(b'#')) && self.raw_string_ahead() => SKind::Str(self.raw_string()?),
            b'\'' => {
                self.i += 1;
                let rest = &self.s[self.i..];
                let mut it = rest.char_indices();
                let ch = match it.next() {
                    Some((_, '\\')) => {
                        let (_, e) = it.next().ok_or_else(|| self.err("expected a char"))?;
                        self.i += 2;
                        match e {
                            'n' => '\n',
                            't' => '\t',
                            'r' => '\r',
                            '0' => '\0',
                            other => other,
                        }
                    }
                    Some((_, ch)) => {
                        self.i += ch.len_utf8();
                        ch
                    }
                    None => return Err(self.err("expected a char")),
                };
                if self.peek() != Some(b'\'') {
                    return Err(self.err("expected `'` closing the char"));
                }
                self.i += 1;
                SKind::Char(ch)
            }
            b'[' => {
                self.i += 1;
                SKind::List(self.values_until(b']', "expected `,` or `]` in the list")?)
            }
            b'{' => {
                self.i += 1;
                let mut entries = Vec::new();
                loop {
                    self.ws()?;
                    if self.peek() == Some(b'}') {
                        self.i += 1;
                        break;
                    }
                    let k = self.value()?;
                    self.ws()?;
                    if self.peek() != Some(b':') {
                        return Err(self.err("expected `:` after the map key"));
                    }
                    self.i += 1;
                    let v = self.value()?;
                    entries.push((k, v));
                    self.ws()?;
                    match self.peek() {
                        Some(b',') => self.i += 1,
                        Some(b'}') => {}
                        _ => return Err(self.err("expected `,` or `}` in the map")),
                    }
                }
                SKind::Map(entries)
            }
            b'(' => self.parens(None)?,
            b'-' | b'+' | b'.' | b'0'..=b'9' => self.number()?,
            _ => {
                let (name, nspan) = self.ident().ok_or_else(|| self.err("expected a value"))?;
                let save = self.i;
                self.ws()?;
                if self.peek() == Some(b'(') {
                    self.parens(Some((name, nspan)))?
                } else {
                    self.i = save;
                    match name.as_str() {
                        "true" => SKind::Bool(true),
                        "false" => SKind::Bool(false),
                        "inf" | "NaN" => SKind::Num(if name == "inf" { f64::INFINITY } else { f64::NAN }, name),
                        _ => SKind::Ident(name),
                    }
                }
            }
        };
        Ok(SValue { span: start..self.i, kind })
    }
    /// Comma-separated values up to `close` (consumed); a trailing comma is allowed.
    fn values_until(&mut self, close: u8, expected: &str) -> Result<Vec<SValue>, SyntaxError> {
        let mut items = Vec::new();
        loop {
            self.ws()?;
            if self.peek() == Some(close) {
                self.i += 1;
                return Ok(items);
            }
            items.push(self.value()?);
            self.ws()?;
            match self.peek() {
                Some(b',') => self.i += 1,
                Some(c) if c == close => {}
                _ => return Err(self.err(expected)),
            }
        }
    }
    fn raw_string_ahead(&self) -> bool {
        let mut j = self.i + 1;
        while self.b.get(j) == Some(&b'#') {
            j += 1;
        }
        self.b.get(j) == Some(&b'"')
    }
    fn raw_string(&mut self) -> Result<String, SyntaxError> {
        self.i += 1;
        let mut hashes = 0;
        while self.peek() == Some(b'#') {
            hashes += 1;
            self.i += 1;
        }
        self.i += 1; // the quote
        let close: String = std::iter::once('"').chain(std::iter::repeat_n('#', hashes)).collect();
        match self.s[self.i..].find(&close) {
            Some(k) => {
                let text = self.s[self.i..self.i + k].to_string();
                self.i += k + close.len();
                Ok(text)
            }
            None => Err(self.err("expected the end of the raw string")),
        }
    }
    fn string(&mut self) -> Result<String, SyntaxError> {
        self.i += 1;
        let mut out = String::new();
        loop {
            let rest = &self.s[self.i..];
            let mut chars = rest.chars();
            match chars.next() {
                None => return Err(self.err("expected `\"` closing the string")),
                Some('"') => {
                    self.i += 1;
                    return Ok(out);
                }
                Some('\\') => {
                    let e = chars.next().ok_or_else(|| self.err("expected an escape"))?;
                    self.i += 1 + e.len_utf8();
                    match e {
                        'n' => out.push('\n'),
                        't' => out.push('\t'),
                        'r' => out.push('\r'),
                        '0' => out.push('\0'),
                        'u' => {
                            // \u{XXXX}
                            let r = &self.s[self.i..];
                            let end = r.find('}').ok_or_else(|| self.err("expected `}` in the escape"))?;
                            let hex = r[1..end].to_string();
                            let ch = u32::from_str_radix(&hex, 16)
                                .ok()
                                .and_then(char::from_u32)
                                .ok_or_else(|| self.err("expected a unicode escape"))?;
                            out.push(ch);
                            self.i += end + 1;
                        }
                        other => out.push(other),
                    }
                }
                Some(c) => {
                    out.push(c);
                    self.i += c.len_utf8();
                }
            }
        }
    }
    fn number(&mut self) -> Result<SKind, SyntaxError> {
        let start = self.i;
        while let Some(c) = self.peek() {
            if c.is_ascii_alphanumeric() || matches!(c, b'.' | b'-' | b'+' | b'_') {
                // an exponent sign only after e/E
                if matches!(c, b'-' | b'+') && self.i > start && !matches!(self.b[self.i - 1], b'e' | b'E') {
                    break;
                }
                self.i += 1;
            } else {
                break;
            }
        }
        let text = &self.s[start..self.i];
        let clean: String = text.chars().filter(|&c| c != '_').collect();
        let v = if let Some(h) = clean.strip_prefix("0x") {
            i64::from_str_radix(h, 16).map(|v| v as f64).ok()
        } else if clean == "inf" || clean == "+inf" {
            Some(f64::INFINITY)
        } else if clean == "-inf" {
            Some(f64::NEG_INFINITY)
        } else {
            // integer suffixes such as 1u8 are RON too
            let trimmed = clean.trim_end_matches(|c: char| c.is_ascii_alphabetic() && c != 'e' && c != 'E');
            trimmed.parse::<f64>().ok()
        };
        match v {
            Some(v) => Ok(SKind::Num(v, text.to_string())),
            None => {
                self.i = start;
                Err(self.err("expected a number"))
            }
        }
    }
    fn parens(&mut self, name: Option<(String, Span)>) -> Result<SKind, SyntaxError> {
        self.i += 1;
        self.ws()?;
        // A struct when the first item is `ident :` (but not `ident ::`).
        let save = self.i;
        let is_struct = if self.ident().is_some() {
            self.ws()?;
            let r = self.peek() == Some(b':');
            self.i = save;
            r
        } else {
            false
        };
        if is_struct {
            let mut fields = Vec::new();
            loop {
                self.ws()?;
                if self.peek() == Some(b')') {
                    self.i += 1;
                    break;
                }
                let (fname, fspan) = self.ident().ok_or_else(|| self.err("expected a field name"))?;
                self.ws()?;
                if self.peek() != Some(b':') {
                    return Err(self.err("expected `:` after the field name"));
                }
                self.i += 1;
                let v = self.value()?;
                fields.push((fname, fspan, v));
                self.ws()?;
                match self.peek() {
                    Some(b',') => self.i += 1,
                    Some(b')') => {}
                    _ => return Err(self.err("expected `,` or `)` after the field")),
                }
            }
            Ok(SKind::Struct { name, fields })
        } else {
            let items = self.values_until(b')', "expected `,` or `)` in the tuple")?;
            if items.is_empty() {
                // `()` and `Name()` are empty structs as much as empty tuples
                return Ok(SKind::Struct { name, fields: vec![] });
            }
            Ok(SKind::Tuple { name, items })
        }
    }
}

/// 1-based line and column (in characters) of a byte offset.
pub fn line_col(src: &str, at: usize) -> (usize, usize) {
    let at = at.min(src.len());
    let before = &src[..at];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map(|l| l.chars().count()).unwrap_or(0) + 1;
    (line, col)
}

/// The byte offset of a 1-based line and column (in characters).
pub fn offset_of(src: &str, line: usize, col: usize) -> usize {
    let mut off = 0;
    for (i, l) in src.split_inclusive('\n').enumerate() {
        if i + 1 == line {
            return off + l.char_indices().nth(col.saturating_sub(1)).map(|(b, _)| b).unwrap_or(l.len());
        }
        off += l.len();
    }
    src.len()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn whole_numbers_are_read_exactly() {
        let v = parse("[18104939307076969476, 9007199254740993, 1_000, 0x10, 7.0, 1e3, -1, 2.5, 1e300]").unwrap();
        let SKind::List(items) = &v.kind else { panic!() };
        let got: Vec<Option<u64>> = items.iter().map(|x| x.as_u64()).collect();
        assert_eq!(
            got,
            vec![Some(18104939307076969476), Some(9007199254740993), Some(1000), Some(16), Some(7), Some(1000), None, None, None]
        );
    }

    #[test]
    fn spans_of_nested_values() {
        let src = "// c\nPipeline(name: \"x\", nodes: {\"a\": (plugin: \"p\", rate_hz: 10)}, l: [1, -2.5e3], o: Some(3))";
        let v = parse(src).unwrap();
        assert_eq!(v.name(), Some("Pipeline"));
        let (_, _, name) = v.field("name").unwrap();
        assert_eq!(&src[name.span.clone()], "\"x\"");
        let (_, _, nodes) = v.field("nodes").unwrap();
        let SKind::Map(entries) = &nodes.kind else { panic!() };
        let (_, _, rate) = entries[0].1.field("rate_hz").unwrap();
        assert_eq!(&src[rate.span.clone()], "10");
        let (_, _, l) = v.field("l").unwrap();
        let SKind::List(items) = &l.kind else { panic!() };
        assert_eq!(items[1].as_f64(), Some(-2500.0));
        assert_eq!(line_col(src, name.span.start), (2, 16));
        assert_eq!(offset_of(src, 2, 16), name.span.start);
    }

    #[test]
    fn strings_and_comments() {
        let v = parse("/* a /* nested */ b */ (s: \"a\\\"b\\u{e9}\", r: r#\"x\"y\"#, c: 'q')").unwrap();
        assert_eq!(v.field("s").unwrap().2.as_str(), Some("a\"b\u{e9}"));
        assert_eq!(v.field("r").unwrap().2.as_str(), Some("x\"y"));
    }
}
