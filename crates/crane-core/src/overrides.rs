//! Changes to a scenario file's fields, applied to its TOML before validation: what a
//! sweep varies (`rope.length_m=2.5`) and what a training recipe sets on every scene
//! (`lidar.sees = "everything"`).
//!
//! A field is named by its path in the file: table keys joined by dots, an array element
//! by its index (`target.center.1`), an element of an array of tables (`[[obstacles]]`,
//! `[[environment]]`) by its `name` or its index (`obstacles.fence.size.2`). The path must
//! lead to a table that exists, or to a section the file leaves at its defaults (a
//! disturbance section, `[wind]`, `[noise]`, `[actuators]`, starts from its default
//! table; a planner's `[planners.<name>]` from an empty one); its last key may be one the
//! file leaves at its default (`lidar.sees`), and a key the scenario format does not know
//! is refused when the result is parsed. The changed file is then validated like any
//! other, so a value out of range is refused with the field's own message.

use std::fmt;

use crate::error::{OverrideError, ScenarioError};

/// One field set to one value (`rope.length_m=2.5`).
#[derive(Debug, Clone, PartialEq)]
pub struct FieldSet {
    /// The field's path in the scenario file.
    pub path: String,
    /// The value, as TOML.
    pub value: toml::Value,
}

impl FieldSet {
    /// A field and its value.
    pub fn new(path: impl Into<String>, value: toml::Value) -> FieldSet {
        FieldSet {
            path: path.into(),
            value,
        }
    }

    /// Parses `PATH=VALUE`; the value is read as TOML (`2.5`, `true`, `[1, 2, 0.4]`,
    /// `"x"`) or, when it is not TOML, taken as a string (`everything`).
    pub fn parse(spec: &str) -> Result<FieldSet, OverrideError> {
        let (path, value) = spec
            .split_once('=')
            .ok_or_else(|| OverrideError::Malformed {
                spec: spec.to_string(),
            })?;
        let path = path.trim();
        check_path(path)?;
        Ok(FieldSet::new(path, parse_value(value.trim())))
    }

    /// The leaves of a partial scenario table (`{lidar = {sees = "everything"}}`) as
    /// field sets, in key order: how a recipe's `[scenario]` table is applied.
    pub fn from_table(table: &toml::Table) -> Vec<FieldSet> {
        fn walk(prefix: &str, t: &toml::Table, out: &mut Vec<FieldSet>) {
            for (k, v) in t {
                let path = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                match v {
                    toml::Value::Table(sub) => walk(&path, sub, out),
                    leaf => out.push(FieldSet::new(path, leaf.clone())),
                }
            }
        }
        let mut out = Vec::new();
        walk("", table, &mut out);
        out
    }

    /// Sets the field in a scenario file's table.
    pub fn apply(&self, file: &mut toml::Table) -> Result<(), OverrideError> {
        let mut root = toml::Value::Table(std::mem::take(file));
        let result = self.set_in(&mut root);
        if let toml::Value::Table(t) = root {
            *file = t;
        }
        result
    }

    fn set_in(&self, root: &mut toml::Value) -> Result<(), OverrideError> {
        // A path made with `FieldSet::new` has not been checked yet.
        check_path(&self.path)?;
        let segs: Vec<&str> = self.path.split('.').collect();
        let Some((last, parents)) = segs.split_last() else {
            return Err(OverrideError::BadPath {
                path: self.path.clone(),
            });
        };
        let mut here = root;
        for (i, seg) in parents.iter().enumerate() {
            // A section the file leaves at its defaults can still be set: a disturbance
            // section starts from its default table, a planner's table from an empty
            // one (its keys are checked when the planner reads it).
            if let toml::Value::Table(t) = here
                && !t.contains_key(*seg)
            {
                let fresh = match i {
                    0 if *seg == "planners" => Some(toml::Table::new()),
                    0 => crate::disturbance::default_section(seg),
                    1 if segs[0] == "planners" && crate::scenario::PLANNER_TABLES.contains(seg) => {
                        Some(toml::Table::new())
                    }
                    _ => None,
                };
                if let Some(table) = fresh {
                    t.insert((*seg).to_string(), toml::Value::Table(table));
                }
            }
            here = step(here, &segs[..i], seg)?;
        }
        if let toml::Value::Table(t) = here
            && !t.contains_key(*last)
        {
            t.insert((*last).to_string(), self.value.clone());
            return Ok(());
        }
        let slot = step(here, parents, last)?;
        *slot = coerce(slot, self.value.clone());
        Ok(())
    }
}

impl fmt::Display for FieldSet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}={}", self.path, show_value(&self.value))
    }
}

/// A value as a sweep's column shows it: strings bare, the rest as TOML.
pub fn show_value(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// Applies `sets` in order to scenario text; an error names the field.
pub fn apply_all(
    text: &str,
    sets: &[FieldSet],
    file: &std::path::Path,
) -> Result<String, ScenarioError> {
    if sets.is_empty() {
        return Ok(text.to_string());
    }
    let mut table: toml::Table =
        text.parse()
            .map_err(|e: toml::de::Error| ScenarioError::Parse {
                file: file.to_path_buf(),
                line: 0,
                message: e.message().to_string(),
            })?;
    for s in sets {
        s.apply(&mut table)
            .map_err(|source| ScenarioError::Override {
                file: file.to_path_buf(),
                field: s.path.clone(),
                source,
            })?;
    }
    Ok(toml::to_string(&table).expect("a TOML table serialises"))
}

fn check_path(path: &str) -> Result<(), OverrideError> {
    if path.is_empty() || path.split('.').any(str::is_empty) {
        return Err(OverrideError::BadPath {
            path: path.to_string(),
        });
    }
    Ok(())
}

fn parse_value(text: &str) -> toml::Value {
    format!("v = {text}")
        .parse::<toml::Table>()
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(text.to_string()))
}

/// The element `seg` of a table (by key), an array (by index) or an array of tables (by
/// an element's `name` or by index).
fn child<'a>(v: &'a mut toml::Value, seg: &str) -> Option<&'a mut toml::Value> {
    match v {
        toml::Value::Table(t) => t.get_mut(seg),
        toml::Value::Array(a) => {
            if let Ok(i) = seg.parse::<usize>() {
                return a.get_mut(i);
            }
            a.iter_mut().find(|e| {
                e.as_table()
                    .and_then(|t| t.get("name"))
                    .and_then(toml::Value::as_str)
                    == Some(seg)
            })
        }
        _ => None,
    }
}

/// [`child`] of `v`, reached by the keys `walked`, or why there is none.
fn step<'a>(
    v: &'a mut toml::Value,
    walked: &[&str],
    seg: &str,
) -> Result<&'a mut toml::Value, OverrideError> {
    let searchable = matches!(v, toml::Value::Table(_) | toml::Value::Array(_));
    child(v, seg).ok_or_else(|| {
        let (parent, key) = (walked.join("."), seg.to_string());
        if walked.is_empty() {
            OverrideError::NoSection { key }
        } else if searchable {
            OverrideError::NoField { parent, key }
        } else {
            OverrideError::NotATable { parent, key }
        }
    })
}

/// A whole number where the file has a float becomes a float (`2` for `2.0`).
fn coerce(old: &toml::Value, new: toml::Value) -> toml::Value {
    match (old, new) {
        (toml::Value::Float(_), toml::Value::Integer(i)) => toml::Value::Float(i as f64),
        (_, new) => new,
    }
}
