//! The book under docs/ (and the README) against the code: its links resolve offline, its config reference
//! is exactly the config types' keys, its walk-through runs as written, and every table of measured figures
//! says how to regenerate it and when it was measured. `mdbook build`/`mdbook test` run in tests/run-all.sh.

#[path = "book/checks.rs"]
mod checks;
mod common;
#[path = "book/library.rs"]
mod library;
#[path = "book/markdown.rs"]
mod markdown;

use common::{bin, read, repo, scratch};
use markdown::{Page, broken_links, parse};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The book's own pages: every .md under docs/ but the built book.
fn book_pages() -> Vec<PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        let mut entries: Vec<_> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).collect();
        entries.sort();
        for p in entries {
            if p.is_dir() && p.file_name() != Some("book".as_ref()) {
                walk(&p, out);
            } else if p.extension().is_some_and(|e| e == "md") {
                out.push(p);
            }
        }
    }
    let mut out = Vec::new();
    walk(&repo().join("docs"), &mut out);
    out
}

/// Every broken link of the README (bounded by the repository) and of the book's pages (bounded by docs/,
/// since a link out of the book does not survive into the HTML), and every page SUMMARY.md does not list.
fn link_problems() -> Vec<String> {
    let root = repo();
    let docs = root.join("docs");
    let mut problems = Vec::new();
    let report = |problems: &mut Vec<String>, file: &Path, page: &Page, bound: &Path| {
        for (line, target, why) in broken_links(file, page, bound) {
            problems.push(format!("{}:{line}: ({target}) {why}", file.strip_prefix(&root).unwrap_or(file).display()));
        }
    };
    let readme = root.join("README.md");
    report(&mut problems, &readme, &parse(&read(&readme)), &root);
    let summary = parse(&read(&docs.join("SUMMARY.md")));
    for p in book_pages() {
        report(&mut problems, &p, &parse(&read(&p)), &docs);
        let rel = p.strip_prefix(&docs).unwrap().to_string_lossy().into_owned();
        if rel != "SUMMARY.md" && !summary.links.iter().any(|l| l.target == rel) {
            problems.push(format!("docs/{rel}: not in docs/SUMMARY.md (mdbook would not build it)"));
        }
    }
    // The pages that include a file from outside docs/: the included file's own links, against the repository.
    for p in book_pages() {
        for inc in parse(&read(&p)).includes {
            let f = markdown::normalize(&p.parent().unwrap().join(&inc.target));
            if let Ok(text) = std::fs::read_to_string(&f) {
                report(&mut problems, &f, &parse(&text), &root);
            }
        }
    }
    problems
}

#[test]
fn every_link_of_the_readme_and_the_book_resolves() {
    let problems = link_problems();
    assert!(problems.is_empty(), "broken links:\n{}", problems.join("\n"));
}

#[test]
fn the_link_check_finds_a_broken_link_and_a_missing_anchor() {
    let d = scratch("book-links");
    std::fs::write(d.join("a.md"), "# A page\n\n## Second part\n").unwrap();
    let page = parse(
        "see [a](a.md), [its part](a.md#second-part), [gone](b.md), [no such part](a.md#third), \
         `[code](not-a-link.md)`, [out](../elsewhere.md) and [web](https://example.org/x.md)\n",
    );
    let found = broken_links(&d.join("index.md"), &page, &d);
    let targets: Vec<&str> = found.iter().map(|(_, t, _)| t.as_str()).collect();
    assert_eq!(targets, ["b.md", "a.md#third", "../elsewhere.md"], "{found:?}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn the_readme_is_short_and_starts_with_the_two_commands() {
    let text = read(&repo().join("README.md"));
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines.len() <= 150, "README.md has {} lines: move the detail into the book", lines.len());
    for cmd in ["cargo run --release ", "tests/run-all.sh "] {
        let at = lines.iter().position(|l| l.starts_with(cmd));
        assert!(at.is_some_and(|i| i < 40), "README.md: `{cmd}` must stand at the start of a line in the first 40");
    }
}

#[test]
fn the_config_reference_is_exactly_the_config_types() {
    let page = parse(&read(&repo().join("docs/config.md")));
    let problems = checks::reference_problems(&page, &repo());
    assert!(problems.is_empty(), "docs/config.md disagrees with the config types:\n{}", problems.join("\n"));
}

#[test]
fn every_table_of_measured_figures_says_its_command_and_date() {
    let mut problems = Vec::new();
    for p in book_pages() {
        let page = parse(&read(&p));
        for (line, why) in checks::unsourced_tables(&page) {
            problems.push(format!("{}:{line}: {why}", p.strip_prefix(repo()).unwrap().display()));
        }
    }
    assert!(problems.is_empty(), "measured tables without a source:\n{}", problems.join("\n"));
}

/// Runs the walk-through of docs/your-team.md as written: each `<!-- file: PATH -->` block is written,
/// each `sh` block runs in bash (`set -euo pipefail`) in a scratch directory that has the repository's
/// configs/, with the built `auvtb` first on PATH; then what the page says came out is checked.
///
/// Needs `extends` (top-level key of a scenario file): until the loader has it, `auvtb run` refuses the
/// page's file and this test fails on its first `sh` block.
#[test]
fn the_walk_through_runs_as_written() {
    let page = parse(&read(&repo().join("docs/your-team.md")));
    let d = scratch("book-walk");
    std::os::unix::fs::symlink(repo().join("configs"), d.join("configs")).unwrap();
    let bin_dir = Path::new(bin()).parent().unwrap().to_path_buf();
    let path = format!("{}:{}", bin_dir.display(), std::env::var("PATH").unwrap_or_default());
    let (mut files, mut runs) = (0, 0);
    for b in &page.blocks {
        if let Some(f) = &b.file {
            let target = d.join(f);
            std::fs::create_dir_all(target.parent().unwrap()).unwrap();
            std::fs::write(&target, &b.text).unwrap();
            files += 1;
        } else if b.info == "sh" {
            let out = Command::new("bash")
                .args(["-euo", "pipefail", "-c", &b.text])
                .current_dir(&d)
                .env("PATH", &path)
                .output()
                .expect("bash runs");
            assert!(
                out.status.success(),
                "docs/your-team.md:{}: the block failed ({}):\n{}\nstdout:\n{}\nstderr:\n{}",
                b.line,
                out.status,
                b.text,
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            );
            runs += 1;
        }
    }
    assert!(files >= 1 && runs >= 3, "the walk-through lost its blocks: {files} files, {runs} command blocks");
    checks::check_walk_through_outputs(&d);
    let _ = std::fs::remove_dir_all(&d);
}
