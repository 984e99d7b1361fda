//! Configuration: each plugin's typed defaults, a TOML file and `--set a.b.c=value` overrides.
//!
//! A run's configuration is one TOML document. Its sections are `[train]` (the run itself), `[env]`
//! (the env plugin's own keys) and one section named after the algorithm (e.g. `[ppo]`). Defaults
//! come from the plugins; a file and `--set` overrides are layered on top. Every overlay is checked
//! against the defaults: an unknown key is an error listing the valid keys at that level, and a value
//! of the wrong type is an error naming the key and the expected type. Integers are accepted where a
//! float is expected.

use serde::Serialize;
use serde::de::DeserializeOwned;
use std::path::Path;
use toml::{Table, Value};

/// A configuration problem, naming the key or file at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// A key that the defaults do not have.
    #[error("unknown config key `{key}`; valid keys here: {}", valid.join(", "))]
    UnknownKey {
        /// Full dotted key.
        key: String,
        /// Valid keys at that level.
        valid: Vec<String>,
    },
    /// A key that an earlier version had, replaced by another.
    #[error("config key `{key}` no longer exists: {hint}")]
    Renamed {
        /// Full dotted key.
        key: String,
        /// What to write instead.
        hint: String,
    },
    /// A value of the wrong type.
    #[error("config key `{key}`: expected {expected}, got {got}")]
    WrongType {
        /// Full dotted key.
        key: String,
        /// Expected TOML type.
        expected: String,
        /// What was given.
        got: String,
    },
    /// A value of the right type that is not allowed.
    #[error("config key `{key}`: {reason}")]
    Invalid {
        /// Full dotted key.
        key: String,
        /// Why.
        reason: String,
    },
    /// A file that is not valid TOML or cannot be read.
    #[error("{path}: {message}")]
    File {
        /// The file.
        path: String,
        /// Parser or I/O message.
        message: String,
    },
    /// A `--set` argument not of the form `KEY=VALUE`.
    #[error("--set `{arg}`: expected KEY=VALUE with a dotted key, e.g. --set ppo.lr=3e-4")]
    BadSet {
        /// The argument.
        arg: String,
    },
}

/// The defaults of a serialisable config struct as a TOML table.
///
/// # Panics
/// If `value` does not serialise to a TOML table (a programming error in a plugin).
#[must_use]
pub fn table_of<T: Serialize>(value: &T) -> Table {
    match Value::try_from(value) {
        Ok(Value::Table(t)) => t,
        other => panic!("config struct must serialise to a TOML table, got {other:?}"),
    }
}

/// Deserialises a validated table into a typed config.
pub fn from_table<T: DeserializeOwned>(table: &Table, section: &str) -> Result<T, ConfigError> {
    Value::Table(table.clone())
        .try_into()
        .map_err(|e: toml::de::Error| ConfigError::Invalid {
            key: section.to_string(),
            reason: e.message().to_string(),
        })
}

/// A resolved configuration.
#[derive(Clone, Debug, PartialEq)]
pub struct Config {
    /// The whole document.
    pub table: Table,
}

impl Config {
    /// Starts from `defaults` (the whole document with every valid key).
    #[must_use]
    pub fn new(defaults: Table) -> Self {
        Self { table: defaults }
    }

    /// Layers a TOML document over the current values, checking every key and type.
    pub fn overlay(&mut self, overlay: Table, source: &str) -> Result<(), ConfigError> {
        let _ = source;
        merge_checked(&mut self.table, overlay, "")
    }

    /// Layers a TOML file.
    pub fn overlay_file(&mut self, path: &Path) -> Result<(), ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError::File {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        let table: Table = text
            .parse()
            .map_err(|e: toml::de::Error| ConfigError::File {
                path: path.display().to_string(),
                message: e.to_string(),
            })?;
        self.overlay(table, &path.display().to_string())
    }

    /// Applies one `--set key.path=value` override. The value is parsed as TOML (`3e-4`, `true`,
    /// `"text"`, `[1, 2]`); anything that does not parse is taken as a plain string.
    pub fn set(&mut self, arg: &str) -> Result<(), ConfigError> {
        let (key, raw) = arg.split_once('=').ok_or_else(|| ConfigError::BadSet {
            arg: arg.to_string(),
        })?;
        let key = key.trim();
        if key.is_empty() || key.split('.').any(str::is_empty) {
            return Err(ConfigError::BadSet {
                arg: arg.to_string(),
            });
        }
        let value = parse_value(raw.trim());
        let mut overlay = Table::new();
        let parts: Vec<&str> = key.split('.').collect();
        let mut node = &mut overlay;
        for p in &parts[..parts.len() - 1] {
            node = node
                .entry((*p).to_string())
                .or_insert_with(|| Value::Table(Table::new()))
                .as_table_mut()
                .expect("fresh table");
        }
        node.insert(parts[parts.len() - 1].to_string(), value);
        merge_checked(&mut self.table, overlay, "")
    }

    /// A section (e.g. `env`, `ppo`) as a table.
    pub fn section(&self, name: &str) -> Result<&Table, ConfigError> {
        self.table
            .get(name)
            .and_then(Value::as_table)
            .ok_or_else(|| ConfigError::UnknownKey {
                key: name.to_string(),
                valid: self.table.keys().cloned().collect(),
            })
    }

    /// A section deserialised into its typed struct.
    pub fn typed<T: DeserializeOwned>(&self, name: &str) -> Result<T, ConfigError> {
        from_table(self.section(name)?, name)
    }

    /// The document as TOML text.
    #[must_use]
    pub fn to_toml_string(&self) -> String {
        toml::to_string_pretty(&self.table).unwrap_or_default()
    }
}

fn parse_value(raw: &str) -> Value {
    let doc = format!("v = {raw}");
    match doc.parse::<Table>() {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or_else(|| Value::String(raw.to_string())),
        Err(_) => Value::String(raw.to_string()),
    }
}

fn type_name(v: &Value) -> &'static str {
    match v {
        Value::String(_) => "a string",
        Value::Integer(_) => "an integer",
        Value::Float(_) => "a float",
        Value::Boolean(_) => "a boolean",
        Value::Datetime(_) => "a datetime",
        Value::Array(_) => "an array",
        Value::Table(_) => "a table",
    }
}

fn describe(v: &Value) -> String {
    match v {
        Value::String(s) => format!("the string \"{s}\""),
        Value::Table(_) => "a table".to_string(),
        other => format!("{} ({other})", type_name(other)),
    }
}

/// Checks `value` against the type of `default`, converting integers to floats where a float is
/// expected.
fn conform(default: &Value, value: Value, key: &str) -> Result<Value, ConfigError> {
    match (default, value) {
        (Value::Float(_), Value::Integer(i)) => Ok(Value::Float(i as f64)),
        (Value::Array(d), Value::Array(items)) => {
            let Some(proto) = d.first() else {
                return Ok(Value::Array(items));
            };
            let items = items
                .into_iter()
                .enumerate()
                .map(|(i, v)| conform(proto, v, &format!("{key}[{i}]")))
                .collect::<Result<Vec<_>, _>>()?;
            Ok(Value::Array(items))
        }
        (Value::Table(_), Value::Table(_)) => unreachable!("tables are merged by merge_checked"),
        (d, v) if std::mem::discriminant(d) == std::mem::discriminant(&v) => Ok(v),
        (d, v) => Err(ConfigError::WrongType {
            key: key.to_string(),
            expected: type_name(d).to_string(),
            got: describe(&v),
        }),
    }
}

/// Keys that earlier versions had, with what to write instead (full dotted key, hint).
const RENAMED: &[(&str, &str)] = &[(
    "ppo.value_coef",
    "use `ppo.value_loss_weight`, the weight of (v - R)² itself; `value_coef` was applied as 0.5 · value_coef, so value_loss_weight = value_coef / 2 (MISSION §11's 2.0 is value_coef 4)",
)];

/// Merges `overlay` into `base`, refusing keys `base` does not have and values of another type.
pub fn merge_checked(base: &mut Table, overlay: Table, prefix: &str) -> Result<(), ConfigError> {
    for (k, v) in overlay {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        let Some(slot) = base.get_mut(&k) else {
            if let Some((_, hint)) = RENAMED.iter().find(|(old, _)| *old == key) {
                return Err(ConfigError::Renamed {
                    key,
                    hint: (*hint).to_string(),
                });
            }
            return Err(ConfigError::UnknownKey {
                key,
                valid: base.keys().cloned().collect(),
            });
        };
        match (slot, v) {
            (Value::Table(b), Value::Table(o)) => merge_checked(b, o, &key)?,
            (slot @ Value::Table(_), v) => {
                return Err(ConfigError::WrongType {
                    key,
                    expected: type_name(slot).to_string(),
                    got: describe(&v),
                });
            }
            (slot, v) => *slot = conform(slot, v, &key)?,
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn defaults() -> Config {
        Config::new(
            r#"
            [train]
            seed = 1
            [ppo]
            lr = 5e-4
            epochs = 5
            hidden = [64, 64]
            [env]
            objects = ["cube"]
            "#
            .parse()
            .unwrap(),
        )
    }

    #[test]
    fn set_overrides_and_converts_ints_to_floats() {
        let mut c = defaults();
        c.set("ppo.lr=1").unwrap();
        c.set("ppo.epochs=3").unwrap();
        c.set("ppo.hidden=[32, 16, 8]").unwrap();
        c.set("env.objects=[\"gymball\",\"board\"]").unwrap();
        assert_eq!(c.table["ppo"]["lr"].as_float(), Some(1.0));
        assert_eq!(c.table["ppo"]["epochs"].as_integer(), Some(3));
        assert_eq!(c.table["ppo"]["hidden"].as_array().unwrap().len(), 3);
        assert_eq!(c.table["env"]["objects"][1].as_str(), Some("board"));
    }

    #[test]
    fn wrong_type_names_key_and_expected_type() {
        let mut c = defaults();
        let e = c.set("ppo.lr=abc").unwrap_err().to_string();
        assert!(
            e.contains("ppo.lr") && e.contains("expected a float") && e.contains("abc"),
            "{e}"
        );
        let e = c.set("ppo.epochs=2.5").unwrap_err().to_string();
        assert!(
            e.contains("ppo.epochs") && e.contains("expected an integer"),
            "{e}"
        );
        let e = c.set("ppo.hidden=[1, \"x\"]").unwrap_err().to_string();
        assert!(e.contains("ppo.hidden[1]"), "{e}");
        assert_eq!(c, defaults(), "a refused override changes nothing");
    }

    #[test]
    fn unknown_key_lists_valid_keys() {
        let mut c = defaults();
        let e = c.set("ppo.lrr=1e-3").unwrap_err().to_string();
        assert!(
            e.contains("ppo.lrr") && e.contains("epochs, hidden, lr"),
            "{e}"
        );
        let e = c.set("nope.x=1").unwrap_err().to_string();
        assert!(e.contains("env, ppo, train"), "{e}");
        assert!(matches!(c.set("ppo.lr"), Err(ConfigError::BadSet { .. })));
    }

    /// A key an earlier version had says what replaces it, in files as in `--set`.
    #[test]
    fn renamed_key_says_what_replaces_it() {
        let mut c = defaults();
        let e = c.set("ppo.value_coef=2.0").unwrap_err();
        assert!(matches!(e, ConfigError::Renamed { .. }), "{e}");
        let e = e.to_string();
        assert!(
            e.contains("ppo.value_coef")
                && e.contains("ppo.value_loss_weight")
                && e.contains("/ 2"),
            "{e}"
        );
        let overlay: Table = "[ppo]\nvalue_coef = 1.0\n".parse().unwrap();
        let e = c.overlay(overlay, "old.toml").unwrap_err().to_string();
        assert!(e.contains("ppo.value_loss_weight"), "{e}");
    }

    #[test]
    fn file_errors_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bad.toml");
        std::fs::write(&p, "[ppo\nlr = 1").unwrap();
        let e = defaults().overlay_file(&p).unwrap_err().to_string();
        assert!(e.contains("bad.toml"), "{e}");
    }
}
