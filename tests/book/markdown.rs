//! Just enough Markdown for the book's checks: fenced blocks, headings, table rows and links, each with its
//! line number. Fences are ``` or ~~~; nothing inside a fence is a heading, a row or a link.

use std::path::{Path, PathBuf};

/// A fenced block.
#[derive(Debug, Clone)]
pub struct Block {
    /// The info string (`toml`, `sh`, `rust,ignore`), trimmed.
    pub info: String,
    /// The body, without the fences.
    pub text: String,
    /// Line of the opening fence (1-based).
    pub line: usize,
    /// The `<!-- file: PATH -->` marker on the last non-empty line before the fence, if any.
    pub file: Option<String>,
    /// The headings in force (index 0: the level-1 heading, 1: level 2, …).
    pub headings: Vec<String>,
}

/// A table row outside fences.
#[derive(Debug, Clone)]
pub struct Row {
    pub cells: Vec<String>,
    pub line: usize,
    pub headings: Vec<String>,
}

/// A link or image target.
#[derive(Debug, Clone)]
pub struct Link {
    pub target: String,
    pub line: usize,
}

/// An mdBook `{{#include PATH:FROM:TO}}`: lines FROM..=TO of PATH (1-based; `None`: to the end).
#[derive(Debug, Clone)]
pub struct Include {
    pub target: String,
    pub line: usize,
    pub from: Option<usize>,
    pub to: Option<usize>,
    /// Whether the directive stands inside a fenced block of its page.
    pub in_fence: bool,
}

/// The `{{#include …}}` directives of one line.
fn includes_of(line: &str, n: usize, in_fence: bool) -> Vec<Include> {
    let mut out = Vec::new();
    let mut rest = line;
    while let Some(at) = rest.find("{{#include ") {
        let after = &rest[at + 11..];
        let Some(end) = after.find("}}") else { break };
        let mut parts = after[..end].trim().split(':');
        let target = parts.next().unwrap_or_default().to_string();
        let from = parts.next().and_then(|s| s.parse().ok());
        let to = parts.next().and_then(|s| s.parse().ok());
        out.push(Include { target, line: n, from, to, in_fence });
        rest = &after[end..];
    }
    out
}

/// One parsed page.
#[derive(Debug, Clone, Default)]
pub struct Page {
    pub lines: Vec<String>,
    pub blocks: Vec<Block>,
    pub rows: Vec<Row>,
    pub links: Vec<Link>,
    /// `{{#include PATH[:FROM[:TO]]}}` directives.
    pub includes: Vec<Include>,
    /// (level, text, line).
    pub headings: Vec<(usize, String, usize)>,
}

fn set_heading(stack: &mut Vec<String>, level: usize, text: &str) {
    stack.truncate(level - 1);
    while stack.len() < level - 1 {
        stack.push(String::new());
    }
    stack.push(text.to_string());
}

/// Parses `text`.
pub fn parse(text: &str) -> Page {
    let mut page = Page { lines: text.lines().map(str::to_string).collect(), ..Page::default() };
    let mut stack: Vec<String> = Vec::new();
    let mut fence: Option<(String, Block)> = None;
    let mut last_nonempty = String::new();
    for (i, line) in text.lines().enumerate() {
        let n = i + 1;
        let trimmed = line.trim_start();
        page.includes.extend(includes_of(line, n, fence.is_some()));
        if let Some((marker, block)) = &mut fence {
            if trimmed.starts_with(marker.as_str())
                && trimmed.trim_start_matches(marker.chars().next().unwrap()).trim().is_empty()
            {
                page.blocks.push(block.clone());
                fence = None;
            } else {
                block.text.push_str(line);
                block.text.push('\n');
            }
            continue;
        }
        if trimmed.starts_with("```") || trimmed.starts_with("~~~") {
            let marker = trimmed[..3].to_string();
            let file = last_nonempty
                .trim()
                .strip_prefix("<!-- file:")
                .and_then(|s| s.strip_suffix("-->"))
                .map(|s| s.trim().to_string());
            let info = trimmed[3..].trim().to_string();
            fence = Some((marker, Block { info, text: String::new(), line: n, file, headings: stack.clone() }));
            continue;
        }
        if !line.trim().is_empty() {
            last_nonempty = line.to_string();
        }
        let hashes = line.chars().take_while(|c| *c == '#').count();
        if (1..=6).contains(&hashes) && line[hashes..].starts_with(' ') {
            let t = line[hashes..].trim().to_string();
            set_heading(&mut stack, hashes, &t);
            page.headings.push((hashes, t, n));
            continue;
        }
        if trimmed.starts_with('|') {
            let cells = split_row(trimmed);
            page.rows.push(Row { cells, line: n, headings: stack.clone() });
        }
        let bare = strip_code_spans(line);
        page.links.extend(link_targets(&bare).into_iter().map(|target| Link { target, line: n }));
    }
    page
}

/// The cells of a table row, trimmed; `\|` stays inside its cell.
fn split_row(row: &str) -> Vec<String> {
    let mut cells = vec![String::new()];
    let mut chars = row.trim().trim_start_matches('|').chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '\\' if chars.peek() == Some(&'|') => cells.last_mut().unwrap().push(chars.next().unwrap()),
            '|' => cells.push(String::new()),
            _ => cells.last_mut().unwrap().push(c),
        }
    }
    if cells.last().is_some_and(|c| c.trim().is_empty()) {
        cells.pop();
    }
    cells.into_iter().map(|c| c.trim().to_string()).collect()
}

/// `line` with every `code span` blanked, so that a link-like text inside code is not a link.
pub fn strip_code_spans(line: &str) -> String {
    let mut out = String::new();
    let mut in_code = false;
    for c in line.chars() {
        if c == '`' {
            in_code = !in_code;
            out.push(' ');
        } else {
            out.push(if in_code { ' ' } else { c });
        }
    }
    out
}

/// Targets of `[text](target)` and `![alt](target)` on one line (a title after a space is dropped).
pub fn link_targets(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = line;
    while let Some(at) = rest.find("](") {
        let after = &rest[at + 2..];
        let mut depth = 0usize;
        let end = after.char_indices().find(|&(_, c)| match c {
            '(' => {
                depth += 1;
                false
            }
            ')' if depth == 0 => true,
            ')' => {
                depth -= 1;
                false
            }
            _ => false,
        });
        match end {
            Some((e, _)) => {
                let target = after[..e].split_whitespace().next().unwrap_or_default();
                out.push(target.trim_matches(|c| c == '<' || c == '>').to_string());
                rest = &after[e..];
            }
            None => break,
        }
    }
    out
}

/// mdBook's heading id (GitHub's, for these pages): lower case, whitespace to `-`, only alphanumerics, `-`
/// and `_` kept.
pub fn slug(heading: &str) -> String {
    heading
        .chars()
        .filter_map(|c| {
            if c.is_alphanumeric() || c == '_' || c == '-' {
                Some(c.to_lowercase().next().unwrap_or(c))
            } else if c.is_whitespace() {
                Some('-')
            } else {
                None
            }
        })
        .collect()
}

/// Every heading id of a page, repeated headings numbered as mdBook does (`x`, `x-1`, `x-2`).
pub fn anchors(page: &Page) -> Vec<String> {
    let mut counts = std::collections::HashMap::<String, usize>::new();
    page.headings
        .iter()
        .map(|(_, h, _)| {
            let base = slug(h);
            let n = counts.entry(base.clone()).or_default();
            *n += 1;
            if *n == 1 { base } else { format!("{base}-{}", *n - 1) }
        })
        .collect()
}

/// Every broken relative link of `file` (already parsed as `page`): (line, target, why). `root` bounds the
/// targets: a link that leaves it is reported too (in the built book it would point nowhere).
pub fn broken_links(file: &Path, page: &Page, root: &Path) -> Vec<(usize, String, String)> {
    let dir = file.parent().unwrap_or(Path::new("."));
    let mut out = Vec::new();
    let links = page.links.iter().map(|l| (l.line, l.target.as_str(), false));
    for (line, t, is_include) in links.chain(page.includes.iter().map(|i| (i.line, i.target.as_str(), true))) {
        if t.is_empty() || t.contains("://") || t.starts_with("mailto:") {
            continue;
        }
        let (path, anchor) = t.split_once('#').unwrap_or((t, ""));
        let target: PathBuf = if path.is_empty() { file.to_path_buf() } else { normalize(&dir.join(path)) };
        if !is_include && !target.starts_with(root) {
            out.push((line, t.to_string(), format!("leaves {}", root.display())));
            continue;
        }
        if !target.exists() {
            out.push((line, t.to_string(), format!("{} does not exist", target.display())));
            continue;
        }
        if !anchor.is_empty() {
            let ok = target.extension().is_some_and(|e| e == "md")
                && std::fs::read_to_string(&target).is_ok_and(|s| anchors(&parse(&s)).iter().any(|a| a == anchor));
            if !ok {
                out.push((line, t.to_string(), format!("no heading #{anchor} in {}", target.display())));
            }
        }
    }
    for i in &page.includes {
        if let Some(why) = cut_problem(&dir.join(&i.target), i) {
            out.push((i.line, i.target.clone(), why));
        }
    }
    out
}

/// Whether a ranged include cuts its file's fences wrongly: inside a fence of the page, the range must be
/// exactly the body of one block of the file (its lines FROM − 1 and TO + 1 are fences); outside, the range
/// must not split a block (an even number of fence lines).
fn cut_problem(file: &Path, inc: &Include) -> Option<String> {
    inc.from?;
    let text = std::fs::read_to_string(file).ok()?;
    let lines: Vec<&str> = text.lines().collect();
    let from = inc.from.unwrap_or(1);
    let to = inc.to.unwrap_or(lines.len()).min(lines.len());
    let fence = |n: usize| n >= 1 && lines.get(n - 1).is_some_and(|l| l.trim_start().starts_with("```"));
    let fences = (from..=to).filter(|&n| fence(n)).count();
    if inc.in_fence && !(fence(from - 1) && fence(to + 1) && fences == 0) {
        Some(format!("lines {from}..={to} are no longer exactly the body of one code block"))
    } else if !inc.in_fence && fences % 2 == 1 {
        Some(format!("lines {from}..={to} cut a code block in two"))
    } else {
        None
    }
}

/// `a/b/../c` → `a/c`, without touching the file system.
pub fn normalize(p: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            std::path::Component::ParentDir => {
                out.pop();
            }
            std::path::Component::CurDir => {}
            other => out.push(other),
        }
    }
    out
}
