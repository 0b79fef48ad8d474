//! `scenarios/reference.toml` lists every key a scenario takes, each with its
//! unit, range and default (issue 11): this checks it against the parser and
//! the validator themselves, so that the reference cannot fall behind them.

use teleop_common::scenario::{Scenario, ScenarioError};

const REFERENCE: &str = include_str!("../../scenarios/reference.toml");

/// One documented key.
#[derive(Debug, Clone)]
struct Key {
    /// Its table's header as written (`""` top level, `master.arm`, `[[faults]]`).
    table: String,
    key: String,
    value: String,
    comment: String,
    line: usize,
}

/// A table of the reference, active or an alternative (`#> ` lines), as TOML text.
#[derive(Debug, Clone)]
struct Block {
    table: String,
    text: String,
    keys: Vec<Key>,
}

fn header_of(content: &str) -> Option<String> {
    let t = content.trim();
    if t.starts_with("[[") {
        Some(t.to_string())
    } else if t.starts_with('[') {
        Some(t.trim_start_matches('[').trim_end_matches(']').to_string())
    } else {
        None
    }
}

fn key_of(content: &str) -> Option<(String, String)> {
    let (k, v) = content.split_once('=')?;
    let k = k.trim();
    (!k.is_empty() && k.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_'))
        .then(|| (k.to_string(), v.trim().to_string()))
}

fn header_line(table: &str) -> String {
    if table.is_empty() || table.starts_with("[[") { table.to_string() } else { format!("[{table}]") }
}

/// Splits the reference into blocks: each active table, each `#> ` table, and
/// each `#> key` inside an active table (alone with its header).
fn blocks() -> Vec<Block> {
    let mut out: Vec<Block> = vec![Block { table: String::new(), text: String::new(), keys: Vec::new() }];
    let mut active = 0usize; // index of the current active block
    let mut alt: Option<usize> = None; // the alternative table being read
    let mut comment = String::new();
    for (i, line) in REFERENCE.lines().enumerate() {
        let (is_alt, content) = match line.strip_prefix("#> ") {
            Some(rest) => (true, rest),
            None => (false, line),
        };
        if !is_alt {
            alt = None;
        }
        let trimmed = content.trim();
        if let Some(h) = header_of(trimmed) {
            let b = Block { table: h.clone(), text: format!("{}\n", header_line(&h)), keys: Vec::new() };
            out.push(b);
            if is_alt {
                alt = Some(out.len() - 1);
            } else {
                active = out.len() - 1;
            }
            comment.clear();
        } else if let Some(c) = trimmed.strip_prefix('#') {
            if !c.starts_with('>') {
                comment = c.trim().to_string();
            }
        } else if let Some((key, value)) = key_of(trimmed) {
            let target = match (is_alt, alt) {
                (false, _) => active,
                (true, Some(a)) => a,
                (true, None) => {
                    // An alternative key of the active table: a block of its own.
                    let t = out[active].table.clone();
                    out.push(Block { text: format!("{}\n", header_line(&t)), table: t, keys: Vec::new() });
                    out.len() - 1
                }
            };
            let table = out[target].table.clone();
            out[target].text.push_str(&format!("{key} = {value}\n"));
            out[target].keys.push(Key {
                table,
                key,
                value,
                comment: std::mem::take(&mut comment),
                line: i + 1,
            });
        } else if trimmed.is_empty() {
            comment.clear();
        }
    }
    out
}

/// Parses `text` as a scenario beside a `push.csv` (the csv push's example).
fn parse(text: &str) -> Result<Scenario, ScenarioError> {
    static DIR: std::sync::OnceLock<tempfile::TempDir> = std::sync::OnceLock::new();
    let dir = DIR.get_or_init(|| {
        let d = tempfile::tempdir().expect("tmp");
        std::fs::write(d.path().join("push.csv"), "t_s,tau1,tau2\n0,0,0\n1,1,0\n").expect("write");
        d
    });
    Scenario::from_toml_str(text, "reference.toml", dir.path())
}

#[test]
fn the_reference_runs_the_defaults() {
    let reference = parse(REFERENCE).expect("reference.toml is a valid scenario");
    assert_eq!(reference, parse("").expect("defaults"), "every active value must be its key's default");
}

#[test]
fn every_key_has_a_unit_a_range_and_a_default_and_its_block_parses() {
    let blocks = blocks();
    let keys: Vec<&Key> = blocks.iter().flat_map(|b| &b.keys).collect();
    assert!(keys.len() > 100, "{} keys", keys.len());
    for k in &keys {
        let parts: Vec<&str> = k.comment.split(" | ").collect();
        assert_eq!(
            parts.len(),
            4,
            "line {} ({}): `meaning | unit | range | default`: {:?}",
            k.line,
            k.key,
            k.comment
        );
        assert!(parts[2].starts_with("range: "), "line {}: {:?}", k.line, k.comment);
        assert!(parts[3].starts_with("default: "), "line {}: {:?}", k.line, k.comment);
        // A default written as a TOML value is the value an active key holds.
        let default = &parts[3]["default: ".len()..];
        if let (Ok(d), Ok(v)) = (
            toml::from_str::<toml::Table>(&format!("x = {default}")),
            toml::from_str::<toml::Table>(&format!("x = {}", k.value)),
        ) {
            let active = !REFERENCE.lines().nth(k.line - 1).is_some_and(|l| l.starts_with("#>"));
            if active {
                assert_eq!(d, v, "line {}: {} = {} but its default says {default}", k.line, k.key, k.value);
            }
        }
    }
    for b in &blocks {
        parse(&b.text).unwrap_or_else(|e| panic!("the block\n{}\ndoes not parse: {e}", b.text));
    }
}

#[test]
fn the_reference_lists_every_key_the_parser_accepts() {
    let blocks = blocks();
    let documented = |table: &str, key: &str| {
        blocks.iter().flat_map(|b| &b.keys).any(|k| k.table == table && k.key == key)
            || blocks.iter().any(|b| {
                let parent = table.trim_matches(|c| c == '[' || c == ']');
                let sub = if parent.is_empty() { key.to_string() } else { format!("{parent}.{key}") };
                let t = b.table.trim_matches(|c| c == '[' || c == ']');
                t == sub || t.starts_with(&format!("{sub}."))
            })
    };
    let mut probed = 0;
    for b in &blocks {
        let Err(ScenarioError::Syntax { message, .. }) = parse(&format!("{}zz_probe = 1\n", b.text)) else {
            panic!("the probe key was accepted in\n{}", b.text);
        };
        let Some(allowed) = message.lines().find_map(|l| l.split("allowed here: ").nth(1)) else {
            assert!(message.contains("nothing else is allowed"), "{message}");
            continue;
        };
        for key in allowed.split(", ") {
            probed += 1;
            assert!(
                documented(&b.table, key),
                "{:?}: the parser takes `{key}`, which reference.toml does not list",
                b.table
            );
        }
    }
    assert!(probed > 100, "{probed} keys probed");
}

#[test]
fn every_numeric_range_is_the_validators_own() {
    let mut checked = 0;
    for b in blocks() {
        for k in &b.keys {
            let numeric = k.value.parse::<f64>().is_ok()
                || (k.value.starts_with('[') && !k.value.contains('"') && !k.value.starts_with("[["));
            if !numeric {
                continue;
            }
            let text: String = b
                .text
                .lines()
                .map(|l| {
                    if key_of(l).is_some_and(|(key, _)| key == k.key) {
                        format!("{} = 1e308", k.key)
                    } else {
                        l.to_string()
                    }
                })
                .collect::<Vec<_>>()
                .join("\n");
            let Err(ScenarioError::Invalid { errors, .. }) = parse(&text) else { continue };
            let Some(e) = errors.iter().find(|e| e.path.ends_with(&k.key)) else { continue };
            let range = k.comment.split(" | ").nth(2).unwrap_or("");
            assert!(
                range.contains(&e.allowed),
                "line {} ({}): reference.toml says {range:?}, the validator {:?}",
                k.line,
                k.key,
                e.allowed
            );
            checked += 1;
        }
    }
    assert!(checked > 80, "{checked} ranges checked");
}
