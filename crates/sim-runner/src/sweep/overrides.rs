//! Setting one field of a scenario by a dotted path.
//!
//! The scenario is serialised to a `serde_json::Value`, the path is followed and its end
//! replaced, and the value is deserialised back into a [`Scenario`], so every field the format
//! has can be swept without a list of sweepable fields to keep up to date. Going through an
//! in-memory `Value` (not text) keeps every other `f64` bit for bit.
//!
//! In the path, struct fields are their names, list elements their index (`robots.0.start_um.1`)
//! and an enum with data is entered through its variant name (`coil_system.FourCoil.max_current_a`),
//! which must be the variant the scenario already has. A unit variant is a plain string
//! (`allocator=DirectionPreserving`), `Option` is the value or `null`, and a whole enum with data
//! is a JSON object (`controller={"Pi":{"kp_n_per_m":2e-4,"ki_n_per_m_s":1e-4}}`).

use serde_json::Value;

use super::SweepError;
use crate::scenario::Scenario;

/// A value as written on the command line: JSON when it parses as JSON (numbers, `true`,
/// `null`, `"text"`, arrays, objects), otherwise the text itself as a string (so enum variant
/// names need no quotes).
#[must_use]
pub fn parse_value(text: &str) -> Value {
    serde_json::from_str(text).unwrap_or_else(|_| Value::String(text.to_owned()))
}

/// `base` with each `(path, value text)` set in turn.
///
/// # Errors
/// [`SweepError::BadPath`] naming the first segment that does not exist,
/// [`SweepError::BadValue`] when the scenario does not accept the value.
pub fn apply_overrides(base: &Scenario, sets: &[(&str, &str)]) -> Result<Scenario, SweepError> {
    let mut scenario = base.clone();
    for (path, text) in sets {
        if *path == "seed" {
            return Err(SweepError::BadPath {
                path: (*path).to_owned(),
                reason: "the seed is what --seeds/--runs vary; it cannot be overridden".to_owned(),
            });
        }
        let mut doc = serde_json::to_value(&scenario).map_err(|e| SweepError::BadValue {
            path: (*path).to_owned(),
            value: (*text).to_owned(),
            reason: format!("the scenario cannot be represented for overriding: {e}"),
        })?;
        *field_mut(&mut doc, path)? = parse_value(text);
        // One field at a time, so the error names the value that does not fit.
        scenario = serde_json::from_value(doc).map_err(|e| SweepError::BadValue {
            path: (*path).to_owned(),
            value: (*text).to_owned(),
            reason: e.to_string(),
        })?;
    }
    Ok(scenario)
}

fn field_mut<'a>(doc: &'a mut Value, path: &str) -> Result<&'a mut Value, SweepError> {
    let mut at = doc;
    let mut walked = String::new();
    for segment in path.split('.') {
        let here = if walked.is_empty() {
            "the scenario".to_owned()
        } else {
            format!("`{walked}`")
        };
        let bad = |reason: String| SweepError::BadPath {
            path: path.to_owned(),
            reason,
        };
        at = match at {
            Value::Object(map) => {
                if !map.contains_key(segment) {
                    let keys: Vec<&str> = map.keys().map(String::as_str).collect();
                    let what = if is_variant(&keys) {
                        format!(
                            "{here} is the variant `{}`, not `{segment}`; set the whole value \
                             (e.g. {walked}={{\"{segment}\":{{...}}}}) to change variant",
                            keys[0]
                        )
                    } else {
                        format!(
                            "{here} has no field `{segment}` (it has: {})",
                            keys.join(", ")
                        )
                    };
                    return Err(bad(what));
                }
                map.get_mut(segment).ok_or_else(|| bad(String::new()))?
            }
            Value::Array(items) => {
                let len = items.len();
                let index: usize = segment.parse().map_err(|_| {
                    bad(format!(
                        "{here} is a list: expected an index 0..{len}, got `{segment}`"
                    ))
                })?;
                items.get_mut(index).ok_or_else(|| {
                    bad(format!(
                        "{here} has {len} elements: index {index} is out of range"
                    ))
                })?
            }
            Value::String(variant) if is_variant(&[variant.as_str()]) => {
                return Err(bad(format!(
                    "{here} is the variant `{variant}`, which has no `{segment}`; set the whole \
                     value (e.g. {walked}={{\"{segment}\":{{...}}}}) to change variant"
                )));
            }
            other => {
                return Err(bad(format!(
                    "{here} is `{other}`, which has no field `{segment}`"
                )));
            }
        };
        if !walked.is_empty() {
            walked.push('.');
        }
        walked.push_str(segment);
    }
    Ok(at)
}

/// An externally tagged enum variant serialises as an object with one capitalised key.
fn is_variant(keys: &[&str]) -> bool {
    keys.len() == 1 && keys[0].starts_with(|c: char| c.is_ascii_uppercase())
}
