//! Mutations of valid JSON input files (decks, scenario files, arm data), shared by
//! the in-process property test (`input_mutation.rs`) and the one that runs the
//! binary (`cli_input_mutation.rs`).
//!
//! A mutation is one change to one valid document: a value at some path replaced
//! by the wrong type or an extreme number (written as raw text, so numbers JSON
//! holds but f64 does not, like 1e400, and integers past u64 reach the parser), a
//! field deleted, an unknown field added, a value nested 10–100 000 arrays deep; or
//! one change to the bytes: the file cut short, a byte that is not UTF-8 put in, a
//! byte dropped.
#![allow(dead_code)]

use serde_json::Value;

/// One step of a path into a document.
#[derive(Clone, Debug, PartialEq)]
pub enum Seg {
    Key(String),
    Index(usize),
}

/// `a.b[3].c`, as serde_path_to_error and the validators write paths.
pub fn render(path: &[Seg]) -> String {
    let mut s = String::new();
    for seg in path {
        match seg {
            Seg::Key(k) => {
                if !s.is_empty() {
                    s.push('.');
                }
                s.push_str(k);
            }
            Seg::Index(i) => s.push_str(&format!("[{i}]")),
        }
    }
    s
}

/// Every path in `v` (the root excluded), parents before children.
pub fn paths(v: &Value) -> Vec<Vec<Seg>> {
    fn walk(v: &Value, at: &mut Vec<Seg>, out: &mut Vec<Vec<Seg>>) {
        match v {
            Value::Object(m) => {
                for (k, c) in m {
                    at.push(Seg::Key(k.clone()));
                    out.push(at.clone());
                    walk(c, at, out);
                    at.pop();
                }
            }
            Value::Array(a) => {
                for (i, c) in a.iter().enumerate() {
                    at.push(Seg::Index(i));
                    out.push(at.clone());
                    walk(c, at, out);
                    at.pop();
                }
            }
            _ => {}
        }
    }
    let mut out = Vec::new();
    walk(v, &mut Vec::new(), &mut out);
    out
}

pub fn get<'a>(v: &'a Value, path: &[Seg]) -> Option<&'a Value> {
    path.iter().try_fold(v, |v, seg| match seg {
        Seg::Key(k) => v.get(k.as_str()),
        Seg::Index(i) => v.get(*i),
    })
}

fn get_mut<'a>(v: &'a mut Value, path: &[Seg]) -> Option<&'a mut Value> {
    path.iter().try_fold(v, |v, seg| match seg {
        Seg::Key(k) => v.get_mut(k.as_str()),
        Seg::Index(i) => v.get_mut(*i),
    })
}

/// Raw JSON text put in place of a value: other types, and numbers at and past the
/// edges of what the fields hold.
pub const REPLACEMENTS: &[&str] = &[
    r#""text""#,
    r#""""#,
    "true",
    "null",
    "[]",
    "{}",
    "[1, 2, 3]",
    r#"{"a": 1}"#,
    "0",
    "-0",
    "-0.0",
    "-1",
    "0.5",
    "1e12",
    "1000000000000",
    "4294967297",
    "18446744073709551615",
    "18446744073709551616",
    "-9223372036854775809",
    "1e308",
    "-1e308",
    "1e400",
    "-1e400",
    "1e-400",
    "5e-324",
    "1.7976931348623157e308",
];

/// Bytes put into a file: invalid UTF-8 (a lone continuation byte, a lead byte
/// without its continuation, 0xff), a NUL, and structural characters.
pub const BYTES: &[u8] = &[
    0xff, 0x80, 0xc3, 0xed, 0x00, b'{', b'[', b'"', b',', b':', b'\\',
];

/// What to do to a document.
#[derive(Clone, Debug)]
pub enum Mutation {
    /// The value at the path replaced by raw text.
    Replace(Vec<Seg>, String),
    /// The value at the path removed (from its object or array).
    Delete(Vec<Seg>),
    /// An unknown field added to the object at the path (the root if empty).
    Unknown(Vec<Seg>),
    /// The value at the path inside `depth` arrays.
    Nest(Vec<Seg>, usize),
    /// The text cut after this many bytes (fewer than the document has).
    Truncate(usize),
    /// A byte put in at a position.
    InsertByte(usize, u8),
    /// The byte at a position dropped.
    DeleteByte(usize),
}

impl Mutation {
    /// The path the mutation is at, for the value-level ones.
    pub fn path(&self) -> Option<&[Seg]> {
        match self {
            Mutation::Replace(p, _)
            | Mutation::Delete(p)
            | Mutation::Unknown(p)
            | Mutation::Nest(p, _) => Some(p),
            _ => None,
        }
    }
}

/// The unknown field's name (no struct of the crate has it).
pub const UNKNOWN_FIELD: &str = "zz_not_a_field";
const PLACEHOLDER: &str = "@@MUTATED_VALUE@@";

/// Picks a mutation of `doc` from four numbers (proptest draws them, so a failing
/// case shrinks to small ones): `kind` chooses the mutation, `at` the path or
/// byte position, `what` the replacement, byte or depth.
pub fn choose(doc: &Value, text_len: usize, kind: u8, at: usize, what: usize) -> Mutation {
    let all = paths(doc);
    let path = all[at % all.len()].clone();
    match kind % 8 {
        0 | 1 => Mutation::Replace(path, REPLACEMENTS[what % REPLACEMENTS.len()].to_string()),
        2 => Mutation::Delete(path),
        3 => {
            // An object: the root, or the nearest object at or above the path.
            let mut p = path;
            while !p.is_empty() && !get(doc, &p).is_some_and(Value::is_object) {
                p.pop();
            }
            Mutation::Unknown(p)
        }
        4 => Mutation::Nest(path, [10, 127, 128, 129, 1000, 100_000][what % 6]),
        5 => Mutation::Truncate(at % text_len),
        6 => Mutation::InsertByte(at % (text_len + 1), BYTES[what % BYTES.len()]),
        _ => Mutation::DeleteByte(at % text_len),
    }
}

/// The mutated file: `doc` written as pretty JSON with the mutation applied.
pub fn apply(doc: &Value, m: &Mutation) -> Vec<u8> {
    let text = serde_json::to_string_pretty(doc).unwrap();
    let with_raw = |path: &[Seg], raw: &str| {
        let mut d = doc.clone();
        *get_mut(&mut d, path).expect("a path of the document") = Value::from(PLACEHOLDER);
        serde_json::to_string_pretty(&d)
            .unwrap()
            .replacen(&format!("\"{PLACEHOLDER}\""), raw, 1)
            .into_bytes()
    };
    match m {
        Mutation::Replace(path, raw) => with_raw(path, raw),
        Mutation::Nest(path, depth) => {
            let inner = serde_json::to_string(get(doc, path).unwrap()).unwrap();
            with_raw(
                path,
                &format!("{}{inner}{}", "[".repeat(*depth), "]".repeat(*depth)),
            )
        }
        Mutation::Delete(path) => {
            let mut d = doc.clone();
            let (last, parent) = path.split_last().unwrap();
            match (get_mut(&mut d, parent).unwrap(), last) {
                (Value::Object(o), Seg::Key(k)) => {
                    o.remove(k);
                }
                (Value::Array(a), Seg::Index(i)) => {
                    a.remove(*i);
                }
                _ => unreachable!("paths() pairs keys with objects"),
            }
            serde_json::to_string_pretty(&d).unwrap().into_bytes()
        }
        Mutation::Unknown(path) => {
            let mut d = doc.clone();
            get_mut(&mut d, path)
                .and_then(Value::as_object_mut)
                .expect("an object")
                .insert(UNKNOWN_FIELD.into(), Value::from(1));
            serde_json::to_string_pretty(&d).unwrap().into_bytes()
        }
        Mutation::Truncate(n) => text.as_bytes()[..*n].to_vec(),
        Mutation::InsertByte(i, b) => {
            let mut v = text.into_bytes();
            v.insert(*i, *b);
            v
        }
        Mutation::DeleteByte(i) => {
            let mut v = text.into_bytes();
            v.remove(*i);
            v
        }
    }
}

/// Whether a mutation can only give an invalid file, whatever the document (the
/// process-level test uses only these, so every case must exit 1): a cut (the
/// closing brace of the root is the last byte of the pretty text, so any cut loses
/// it), a byte that is not UTF-8 (serde_json refuses it inside strings and out),
/// an unknown field in a struct that denies them, and 1000 or more levels of
/// nesting (past serde_json's limit of 128, whatever the field's type).
pub fn always_invalid(m: &Mutation) -> bool {
    match m {
        Mutation::Truncate(_) => true,
        Mutation::InsertByte(_, b) => *b >= 0x80,
        Mutation::Nest(_, d) => *d >= 1000,
        _ => false,
    }
}

/// Whether `path` (as written in a message, `a.b[3].c`) leads to a value in `doc`,
/// or to a field left out of an object of `doc` (which then has its default).
pub fn resolves(doc: &Value, path: &str) -> bool {
    if resolves_exactly(doc, path) {
        return true;
    }
    match path.rsplit_once('.') {
        Some((parent, key)) => {
            !key.contains('[')
                && !key.is_empty()
                && resolves_exactly(doc, parent)
                && lookup(doc, parent).is_some_and(Value::is_object)
        }
        None => false,
    }
}

fn lookup<'a>(doc: &'a Value, path: &str) -> Option<&'a Value> {
    let mut v = doc;
    for part in path.split('.') {
        let (key, rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        if !key.is_empty() {
            v = v.get(key)?;
        }
        for idx in rest.split('[').filter(|s| !s.is_empty()) {
            v = v.get(idx.strip_suffix(']')?.parse::<usize>().ok()?)?;
        }
    }
    Some(v)
}

fn resolves_exactly(doc: &Value, path: &str) -> bool {
    lookup(doc, path).is_some()
}

/// Whether `message` names a field of the document or, for a file that is no
/// longer JSON, where the parse stopped.
///
/// - A parse error ("... at line L column C") after a value-level mutation must give
///   the path of the mutated value or of a value containing it (serde names the
///   innermost value it was reading; inside an internally tagged enum, such as a
///   deck's elements, that is the enum), or say which field is missing, unknown or
///   doubled (serde's "missing field `x`": the top level has no path).
/// - A validation error must give a path that leads to a value in the mutated or
///   the seed document (a validator names the field it checked, which may be
///   another than the one mutated, or one the mutation removed), or say which
///   field.
/// - An error of the engine building or running a model that passed the checks
///   names the element, node, body, joint or contact by its number.
/// - After a byte-level mutation, the position of the parse error is enough: the
///   document may no longer have the field the parser was in.
pub fn names_a_field(message: &str, seed: &Value, mutated: Option<&Value>, m: &Mutation) -> bool {
    let says_which = ["missing field `", "unknown field `", "duplicate field `"]
        .iter()
        .any(|s| message.contains(s));
    let parse_error = message.contains(" at line ") && message.contains(" column ");
    // The engine's errors, for a model that passed the checks, name the item
    // ("element 0: the two nodes coincide", "rigid body 1 state").
    let engine_item = ["element ", "node ", "rigid body ", "joint ", "contact "]
        .iter()
        .any(|item| {
            message
                .match_indices(item)
                .any(|(i, _)| message[i + item.len()..].starts_with(|c: char| c.is_ascii_digit()))
        });
    let docs: Vec<&Value> = std::iter::once(seed).chain(mutated).collect();
    let named_path = || {
        message.split(": ").any(|part| {
            // A validator may add a note after the path: "ligaments[0] (name)".
            let part = part.split(' ').next().unwrap_or("");
            !part.is_empty() && docs.iter().any(|d| resolves(d, part))
        })
    };
    match m.path() {
        None => parse_error || named_path() || engine_item,
        Some(path) if parse_error => {
            says_which
                // The value itself or one containing it (a mutated value may be
                // read further, as a struct from an array: `gains[0]`).
                || (1..=path.len()).any(|k| message.contains(&render(&path[..k])))
        }
        Some(_) => says_which || named_path() || engine_item,
    }
}

/// Table 3's closed-loop rows as scenario files: 29 and 32 on the rigid arm, and,
/// with every generator parameter written out, the deformable arm (33) and the
/// contact elbow (28); and the example scenario files.
pub fn scenario_seeds() -> Vec<(String, Value)> {
    let mut seeds = Vec::new();
    for id in [29, 32] {
        let mut s = solver::scenario::ClosedLoopScenario::table3(id).unwrap();
        s.lower_arm = solver::scenario::LowerArm::Rigid;
        seeds.push((format!("sim{id}.json"), serde_json::to_value(&s).unwrap()));
    }
    let mut s = solver::scenario::ClosedLoopScenario::table3(33).unwrap();
    s.deformable_arm = Some(Default::default());
    seeds.push(("sim33.json".into(), serde_json::to_value(&s).unwrap()));
    let mut s = solver::scenario::ClosedLoopScenario::table3(28).unwrap();
    s.deformable_arm = Some(Default::default());
    s.contact_elbow = Some(Default::default());
    seeds.push(("sim28.json".into(), serde_json::to_value(&s).unwrap()));
    // The example files of docs/closed-loop.md, as a user would start from them.
    for name in ["pulse_0.5n_no_damper.json", "pulse_2n_no_damper.json"] {
        let path = format!("{}/examples/scenarios/{name}", env!("CARGO_MANIFEST_DIR"));
        let text = std::fs::read_to_string(path).unwrap();
        seeds.push((name.to_string(), serde_json::from_str(&text).unwrap()));
    }
    seeds
}
