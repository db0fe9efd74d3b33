//! The stages' JSON outputs as the report reads them: each one optional (absent: the stage did
//! not run), read as untyped JSON so that the report depends on no stage's types, only on the
//! keys it shows; a key the report looks for and does not find shows as `-`.

use serde_json::Value;
use std::path::Path;

/// One JSON output of a stage.
pub enum Json {
    Found(Value),
    /// The file does not exist.
    Missing,
    /// It exists but could not be read or parsed (the reason).
    Unreadable(String),
}

impl Json {
    /// Read `dir/rel`.
    pub fn read(dir: &Path, rel: &str) -> Json {
        let p = dir.join(rel);
        if !p.exists() {
            return Json::Missing;
        }
        match std::fs::read_to_string(&p) {
            Err(e) => Json::Unreadable(format!("{rel}: {e}")),
            Ok(t) => match serde_json::from_str(&t) {
                Ok(v) => Json::Found(v),
                Err(e) => Json::Unreadable(format!("{rel}: not JSON ({e})")),
            },
        }
    }

    /// The value, when found.
    pub fn value(&self) -> Option<&Value> {
        match self {
            Json::Found(v) => Some(v),
            _ => None,
        }
    }

    /// Why there is no value ("no FILE" or the read error).
    pub fn why(&self, rel: &str) -> String {
        match self {
            Json::Found(_) => String::new(),
            Json::Missing => format!("no {rel}"),
            Json::Unreadable(m) => m.clone(),
        }
    }
}

/// `v[k1][k2]...` as f64.
pub fn f(v: &Value, path: &[&str]) -> Option<f64> {
    get(v, path)?.as_f64()
}

/// `v[k1][k2]...` as str.
pub fn s<'a>(v: &'a Value, path: &[&str]) -> Option<&'a str> {
    get(v, path)?.as_str()
}

/// `v[k1][k2]...` as bool.
pub fn b(v: &Value, path: &[&str]) -> Option<bool> {
    get(v, path)?.as_bool()
}

/// `v[k1][k2]...`.
pub fn get<'a>(v: &'a Value, path: &[&str]) -> Option<&'a Value> {
    let mut c = v;
    for k in path {
        c = c.get(k)?;
    }
    Some(c)
}

/// `v[k]` as an array (empty when absent).
pub fn arr<'a>(v: &'a Value, k: &str) -> &'a [Value] {
    v.get(k)
        .and_then(Value::as_array)
        .map_or(&[][..], Vec::as_slice)
}

/// A list of numbers at `v[k]` (non-numbers as NaN).
pub fn nums(v: &Value, k: &str) -> Vec<f64> {
    arr(v, k)
        .iter()
        .map(|x| x.as_f64().unwrap_or(f64::NAN))
        .collect()
}
