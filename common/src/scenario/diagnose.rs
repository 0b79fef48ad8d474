//! Syntax errors a newcomer can act on: an unknown key is shown at its own
//! line (not its table's header, where serde's buffered enums leave it), with
//! the nearest allowed key suggested.

/// The key and the allowed keys of serde's `unknown field `x`, expected one
/// of `a`, `b`` (or `expected `a``).
fn unknown_field(message: &str) -> Option<(String, Vec<String>)> {
    let rest = message.split("unknown field `").nth(1)?;
    let (key, rest) = rest.split_once('`')?;
    let allowed = rest
        .split_once("expected")
        .map(|(_, list)| list.split('`').skip(1).step_by(2).map(str::to_string).collect())
        .unwrap_or_default();
    Some((key.to_string(), allowed))
}

/// The allowed key nearest to `key`, if it is close enough to be a typo
/// (at most a third of its letters differ, and at least one is shared).
pub fn nearest<'a>(key: &str, allowed: &'a [String]) -> Option<&'a str> {
    allowed
        .iter()
        .map(|a| (strsim::damerau_levenshtein(key, a), a))
        .filter(|(d, a)| *d > 0 && *d <= (key.len().max(a.len()) / 3).max(1))
        .min_by_key(|(d, _)| *d)
        .map(|(_, a)| a.as_str())
}

/// True if `line` assigns `key` (`key = …`, the key bare or quoted).
fn assigns(line: &str, key: &str) -> bool {
    let t = line.trim_start();
    let rest = t
        .strip_prefix(key)
        .or_else(|| t.strip_prefix(&format!("\"{key}\"")))
        .or_else(|| t.strip_prefix(&format!("'{key}'")));
    rest.is_some_and(|r| r.trim_start().starts_with('='))
}

/// The line the parser pointed at (`TOML parse error at line L, column C`), 1-based.
fn reported_line(message: &str) -> Option<usize> {
    let rest = message.split("at line ").nth(1)?;
    rest.split(|c: char| !c.is_ascii_digit()).next()?.parse().ok()
}

/// Rewrites a syntax error about `path` in `text`: an unknown key gets its own
/// line, a caret under it and the nearest allowed key; `path` gains the key
/// when serde left it at the table. Other errors are returned as they are.
/// Returns `(path, message)`.
pub fn explain(text: &str, path: &str, message: &str) -> (String, String) {
    let Some((key, allowed)) = unknown_field(message) else {
        return (path.to_string(), message.to_string());
    };
    let lines: Vec<&str> = text.lines().collect();
    let from = reported_line(message).unwrap_or(1).saturating_sub(1);
    // The key's own line: the reported one if it assigns the key, else the
    // first after it (within the table) that does.
    let at = (from..lines.len())
        .take_while(|i| *i == from || !lines[*i].trim_start().starts_with('['))
        .find(|i| assigns(lines[*i], &key))
        .or_else(|| lines.iter().position(|l| assigns(l, &key)));
    let path = if path.ends_with(&key) || path.is_empty() || path == "." {
        if path.is_empty() || path == "." { key.clone() } else { path.to_string() }
    } else {
        format!("{path}.{key}")
    };
    let mut out = String::new();
    if let Some(i) = at {
        let n = (i + 1).to_string();
        let pad = " ".repeat(n.len());
        let col = lines[i].len() - lines[i].trim_start().len();
        out.push_str(&format!(
            "line {n}: unknown key `{key}`\n{pad} |\n{n} | {}\n{pad} | {}{}\n",
            lines[i],
            " ".repeat(col),
            "^".repeat(key.len())
        ));
    } else {
        out.push_str(&format!("unknown key `{key}`\n"));
    }
    if let Some(near) = nearest(&key, &allowed) {
        out.push_str(&format!("did you mean `{near}`? "));
    }
    if allowed.is_empty() {
        out.push_str("nothing else is allowed in this table");
    } else {
        out.push_str(&format!("allowed here: {}", allowed.join(", ")));
    }
    (path, out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_typo_is_shown_at_its_line_with_the_nearest_key() {
        let text = "[delay]\nkind = \"constant\"\nms = 5\njiter_ms = 3\n";
        let msg = "TOML parse error at line 1, column 1\n  |\n1 | [delay]\n  | ^^^^^^^\nunknown field `jiter_ms`, expected `ms`";
        let (path, out) = explain(text, "delay", msg);
        assert_eq!(path, "delay.jiter_ms");
        assert!(out.starts_with("line 4: unknown key `jiter_ms`"), "{out}");
        assert!(out.contains("4 | jiter_ms = 3") && out.ends_with("allowed here: ms"), "{out}");
        let text = "[surface]\ng1 = 4.0\ng3 = 1.0\n";
        let msg = "TOML parse error at line 3, column 1\nunknown field `g3`, expected one of `a1`, `a2`, `g1`, `g2`, `mu`";
        let (path, out) = explain(text, "surface.g3", msg);
        assert_eq!(path, "surface.g3");
        assert!(out.starts_with("line 3: unknown key `g3`") && out.contains("did you mean `g1`?"), "{out}");
        assert_eq!(nearest("duraton_s", &["duration_s".into(), "name".into()]), Some("duration_s"));
        assert_eq!(nearest("colour", &["rate_hz".into()]), None);
    }

    #[test]
    fn other_errors_pass_unchanged() {
        assert_eq!(
            explain("a = 1", "a", "invalid type: string"),
            ("a".into(), "invalid type: string".into())
        );
    }
}
