//! `extends = "PATH"`: a scenario file that states only what differs from another.
//!
//! The base is read first (its own `extends` first of all, so chains work), then the file's tables are laid
//! over it key by key: a table merges into the base's table of the same name, any other value (a number, a
//! string, an array, an array of tables such as `[[team.vehicles]]` or `[[faults]]`) replaces the base's
//! value whole. `PATH` is relative to the file that names it. A chain that comes back to a file already in
//! it is refused with the chain named.
//!
//! ```toml
//! extends = "../configs/thesis/ch3-nominal.toml"
//!
//! [scenario]
//! name = "my-team"        # everything else of [scenario] comes from the base
//!
//! [team]
//! leader_gains = [1, 0, 0, 0, 0]
//! ```

use super::{ConfigError, err};
use std::path::{Path, PathBuf};

/// The longest chain of bases followed (a guard against a generated chain, not a cycle: those are named).
const MAX_DEPTH: usize = 32;

/// A scenario file as read: its text when it extends nothing (the caller parses it itself, keeping line
/// numbers in its errors), or the merged table of it and its bases.
pub(super) enum Flat {
    /// The file's own text.
    Text(String),
    /// The file laid over its bases.
    Merged(toml::Table),
}

/// `path` with every base it extends merged in.
pub(super) fn flatten_file(path: &Path) -> Result<Flat, ConfigError> {
    let text = read(path)?;
    if !names_a_base(&text) {
        return Ok(Flat::Text(text));
    }
    let table = parse_table(&text, path)?;
    if !table.contains_key("extends") {
        return Ok(Flat::Text(text));
    }
    resolve(table, path, &mut vec![canonical(path)]).map(Flat::Merged)
}

/// `text` (read from nowhere: the embedded default, a sweep point) with its bases merged in, a relative
/// `extends` taken from the working directory.
pub(super) fn flatten_text(text: &str) -> Result<Flat, ConfigError> {
    if !names_a_base(text) {
        return Ok(Flat::Text(text.to_string()));
    }
    let table = parse_table(text, Path::new("toml"))?;
    if !table.contains_key("extends") {
        return Ok(Flat::Text(text.to_string()));
    }
    let here = std::env::current_dir().unwrap_or_default().join("<text>");
    resolve(table, &here, &mut Vec::new()).map(Flat::Merged)
}

/// Whether the text can hold an `extends` key at all (most files cannot: they are parsed once, not twice).
fn names_a_base(text: &str) -> bool {
    text.contains("extends")
}

fn read(path: &Path) -> Result<String, ConfigError> {
    std::fs::read_to_string(path)
        .map_err(|e| err(path.display().to_string(), format!("cannot read the config file: {e}")))
}

fn parse_table(text: &str, origin: &Path) -> Result<toml::Table, ConfigError> {
    text.parse::<toml::Table>().map_err(|e| {
        let at = auv_agents::field::toml_line(text, &e).map(|line| format!(" line {line}"));
        err(format!("{}{}", origin.display(), at.unwrap_or_default()), e.message().replace('\n', " "))
    })
}

fn canonical(path: &Path) -> PathBuf {
    std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf())
}

/// `table` (read from `origin`) over its base, recursively; `chain` holds the files already on the way.
fn resolve(mut table: toml::Table, origin: &Path, chain: &mut Vec<PathBuf>) -> Result<toml::Table, ConfigError> {
    let Some(value) = table.remove("extends") else { return Ok(table) };
    let toml::Value::String(rel) = value else {
        return Err(err(
            format!("{}: extends", origin.display()),
            "must be a path string, e.g. extends = \"../thesis/ch3-nominal.toml\"",
        ));
    };
    let base_path = origin.parent().unwrap_or(Path::new(".")).join(&rel);
    let key = canonical(&base_path);
    if chain.contains(&key) {
        let names: Vec<String> = chain.iter().chain([&key]).map(|p| p.display().to_string()).collect();
        return Err(err("extends", format!("the chain comes back to a file already in it: {}", names.join(" → "))));
    }
    if chain.len() >= MAX_DEPTH {
        return Err(err("extends", format!("more than {MAX_DEPTH} bases in one chain; flatten some of them")));
    }
    if !base_path.is_file() {
        return Err(err(
            format!("{}: extends", origin.display()),
            format!("the base {} does not exist (paths are relative to the file that names them)", base_path.display()),
        ));
    }
    chain.push(key);
    let base_text = read(&base_path)?;
    let base = resolve(parse_table(&base_text, &base_path)?, &base_path, chain)?;
    chain.pop();
    Ok(merge(base, table))
}

/// `over` laid over `base`: tables merge key by key, everything else replaces.
fn merge(mut base: toml::Table, over: toml::Table) -> toml::Table {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => {
                let inner = std::mem::take(b);
                *b = merge(inner, o);
            }
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
    base
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(text: &str) -> toml::Table {
        text.parse().unwrap()
    }

    /// Tables merge key by key at every depth; scalars and arrays (of tables too) replace whole.
    #[test]
    fn tables_merge_and_everything_else_replaces() {
        let base =
            table("a = 1\nlist = [1, 2, 3]\n[s]\nx = 1\ny = 2\n[s.deep]\np = 1\nq = 2\n[[v]]\nid = 1\n[[v]]\nid = 2\n");
        let over = table("list = [9]\n[s]\ny = 20\n[s.deep]\nq = 30\n[[v]]\nid = 7\n[new]\nz = 1\n");
        let m = merge(base, over);
        let want =
            table("a = 1\nlist = [9]\n[s]\nx = 1\ny = 20\n[s.deep]\np = 1\nq = 30\n[[v]]\nid = 7\n[new]\nz = 1\n");
        assert_eq!(m, want);
    }
}
