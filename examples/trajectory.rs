//! One env's trajectory for a seed and given actions, as JSON: the Rust reference the Python
//! package's tests (`python/tests/test_trajectory.py`) compare `zoo.make` / `zoo.make_vec` against.
//!
//! ```text
//! trajectory --env NAME --seed S [--set KEY=VALUE]... < actions.json > trajectory.json
//! ```
//!
//! `actions.json` is a list of steps, each a flat list of all agents' actions (roster order).
//! The env is built as `zoo train --env NAME --set env.KEY=VALUE` builds it, reset with `Some(S)`,
//! then stepped; an episode that ends is followed by `reset(None)` (the env's generator continues).
//! The output is a list of events, `{"reset": {obs, state}}` or `{"step": {obs, state, rewards,
//! info, terminated, truncated}}`, floats written as the shortest decimal that reads back as the
//! same `f32`.

use serde_json::{Value, json};
use std::io::Read;
use std::process::ExitCode;
use zoo_core::env::EnvBuffers;
use zoo_core::{Config, Registry, ZooError};

// Link every plugin, as the `zoo` binary does.
use zoo as _;

fn run(args: &[String]) -> Result<Value, ZooError> {
    let usage = || {
        ZooError::Config(zoo_core::ConfigError::Invalid {
            key: "arguments".into(),
            reason: "usage: trajectory --env NAME --seed S [--set KEY=VALUE]... < actions.json"
                .into(),
        })
    };
    let (mut env, mut seed, mut sets) = (None, None, Vec::new());
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let v = it.next().ok_or_else(usage)?;
        match a.as_str() {
            "--env" => env = Some(v.clone()),
            "--seed" => seed = Some(v.parse::<u64>().map_err(|_| usage())?),
            "--set" => sets.push(v.clone()),
            _ => return Err(usage()),
        }
    }
    let (name, seed) = (env.ok_or_else(usage)?, seed.ok_or_else(usage)?);
    let registry = Registry::collect()?;
    let plugin = registry.env(&name)?;
    let mut doc = toml::Table::new();
    doc.insert(
        "env".into(),
        toml::Value::Table((plugin.default_config)(&registry)),
    );
    let mut config = Config::new(doc);
    for s in &sets {
        config.set(&format!("env.{s}"))?;
    }
    let mut env = (plugin.build)(config.section("env")?, &registry)?;
    let mut text = String::new();
    std::io::stdin()
        .read_to_string(&mut text)
        .map_err(|e| ZooError::io("<stdin>", e))?;
    let actions: Vec<Vec<f32>> = serde_json::from_str(&text)
        .map_err(|e| ZooError::Other(format!("actions on stdin: {e}")))?;

    let spec = env.spec().clone();
    let mut bufs = EnvBuffers::new(&spec);
    env.reset(Some(seed), bufs.out());
    let mut events = vec![json!({"reset": {"obs": bufs.obs, "state": bufs.state}})];
    for (t, act) in actions.iter().enumerate() {
        if act.len() != spec.total_act_dim() {
            return Err(ZooError::Other(format!(
                "actions on stdin: step {t} has {} values, `{name}` takes {}",
                act.len(),
                spec.total_act_dim()
            )));
        }
        let done = env.step(act, bufs.out());
        events.push(json!({"step": {
            "obs": bufs.obs, "state": bufs.state, "rewards": bufs.rewards, "info": bufs.info,
            "terminated": done.terminated, "truncated": done.truncated && !done.terminated,
        }}));
        if done.any() {
            env.reset(None, bufs.out());
            events.push(json!({"reset": {"obs": bufs.obs, "state": bufs.state}}));
        }
    }
    Ok(Value::Array(events))
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match run(&args) {
        Ok(v) => {
            println!("{v}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(if e.is_input_error() { 2 } else { 1 })
        }
    }
}
