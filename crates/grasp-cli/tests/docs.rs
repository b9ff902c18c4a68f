//! Every `grasp` command the guide shows is one the command line accepts: the `sh` blocks
//! of `README.md`, `docs/*.md` and the crates' and packages' READMEs are read, each command
//! that starts with `grasp` (or `cargo run --release --`, which runs it) is checked against
//! the CLI's own definition (`grasp_cli::check_args`, clap's parser of the binary). A
//! renamed or removed flag or subcommand fails here with the page and line that show it.
//!
//! A synopsis line shows optional parts in brackets and alternatives with `|`
//! (`[--format auto|native]`): the brackets are dropped, the first alternative is taken
//! and `...` is ignored, so every optional flag it names is checked too.

use std::path::{Path, PathBuf};

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The pages whose commands are checked.
fn pages() -> Vec<PathBuf> {
    let root = workspace();
    let mut pages = vec![root.join("README.md"), root.join("python/README.md")];
    for dir in ["docs", "crates", "python"] {
        let Ok(entries) = std::fs::read_dir(root.join(dir)) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            if dir == "docs" && p.extension().is_some_and(|x| x == "md") {
                pages.push(p);
            } else if dir != "docs" && p.join("README.md").is_file() {
                pages.push(p.join("README.md"));
            }
        }
    }
    pages.sort();
    pages.dedup();
    pages
}

/// Each page as its path from the repository's root and its text.
fn page_texts() -> Vec<(String, String)> {
    let root = workspace();
    pages()
        .into_iter()
        .map(|page| {
            let text = std::fs::read_to_string(&page).unwrap();
            let name = page
                .strip_prefix(&root)
                .unwrap_or(&page)
                .display()
                .to_string();
            (name, text)
        })
        .collect()
}

/// `(line number, line)` of each shell command in the page's `sh` blocks, continuation
/// lines joined (numbered by their first line).
fn shell_lines(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let mut in_sh = false;
    let mut pending: Option<(usize, String)> = None;
    for (i, line) in text.lines().enumerate() {
        let trimmed = line.trim_start();
        if trimmed.starts_with("```") {
            in_sh = !in_sh && matches!(trimmed.trim_end(), "```sh" | "```bash" | "```shell");
            continue;
        }
        if !in_sh {
            continue;
        }
        let (start, mut acc) = pending.take().unwrap_or((i + 1, String::new()));
        match line.strip_suffix('\\') {
            Some(head) => {
                acc.push_str(head);
                acc.push(' ');
                pending = Some((start, acc));
            }
            None => {
                acc.push_str(line);
                out.push((start, acc));
            }
        }
    }
    out
}

/// A synopsis's optional parts and alternatives made concrete: `[--mode episode|literal]`
/// becomes `--mode episode`; `...` goes.
fn concrete(line: &str) -> String {
    let mut out = String::new();
    let mut rest = line;
    while let Some(open) = rest.find('[') {
        // A bracket inside quotes (a TOML or JSON value) is text, not a synopsis.
        if rest[..open].matches(['"', '\'']).count() % 2 == 1 {
            break;
        }
        let Some(len) = rest[open..].find(']') else {
            break;
        };
        out.push_str(&rest[..open]);
        let group = &rest[open + 1..open + len];
        let words: Vec<&str> = group
            .split_whitespace()
            .map(|w| w.split('|').next().unwrap_or(w))
            .collect();
        out.push_str(&words.join(" "));
        rest = &rest[open + len + 1..];
    }
    out.push_str(rest);
    out.replace("...", " ").replace('…', " ")
}

/// Splits a shell line into its simple commands (at `&&`, `||`, `|`, `;`, `&`), each as
/// its words, quotes removed; a `#` that starts a word ends the line.
fn commands(line: &str) -> Vec<Vec<String>> {
    let mut cmds = vec![Vec::new()];
    let mut word: Option<String> = None;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '\'' | '"' => {
                let w = word.get_or_insert_with(String::new);
                for q in chars.by_ref() {
                    if q == c {
                        break;
                    }
                    w.push(q);
                }
            }
            '#' if word.is_none() => break,
            '&' | '|' | ';' => {
                if let Some(w) = word.take() {
                    cmds.last_mut().unwrap().push(w);
                }
                while chars.peek().is_some_and(|n| matches!(n, '&' | '|')) {
                    chars.next();
                }
                cmds.push(Vec::new());
            }
            c if c.is_whitespace() => {
                if let Some(w) = word.take() {
                    cmds.last_mut().unwrap().push(w);
                }
            }
            c => word.get_or_insert_with(String::new).push(c),
        }
    }
    if let Some(w) = word.take() {
        cmds.last_mut().unwrap().push(w);
    }
    cmds.retain(|c| !c.is_empty());
    cmds
}

/// The `grasp` command line of a simple command, if it runs `grasp`.
fn grasp_args(words: &[String]) -> Option<Vec<String>> {
    let words: Vec<&str> = words.iter().map(String::as_str).collect();
    match words.as_slice() {
        ["grasp", ..] => Some(words.iter().map(|w| w.to_string()).collect()),
        ["cargo", "run", "--release", "--", rest @ ..] | ["cargo", "run", "--", rest @ ..] => Some(
            std::iter::once("grasp")
                .chain(rest.iter().copied())
                .map(String::from)
                .collect(),
        ),
        _ => None,
    }
}

#[test]
fn every_grasp_command_the_guide_shows_parses() {
    let mut checked = 0;
    let mut failures = Vec::new();
    for (name, text) in page_texts() {
        for (line_no, line) in shell_lines(&text) {
            for cmd in commands(&concrete(&line)) {
                let Some(args) = grasp_args(&cmd) else {
                    continue;
                };
                checked += 1;
                if let Err(e) = grasp_cli::check_args(&args) {
                    failures.push(format!(
                        "{name}:{line_no}: `{}`: {}",
                        args.join(" "),
                        e.render().to_string().lines().next().unwrap_or("")
                    ));
                }
            }
        }
    }
    assert!(
        checked >= 15,
        "only {checked} grasp commands found in the guide: is the reader broken?"
    );
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn the_reader_finds_synopses_pipes_and_continuations() {
    let page = "text\n```sh\ngrasp learn F --out D [--mode episode|literal] ... # comment\n\
                grasp sim --out d && grasp learn d/f --out o --actions-jsonl - | grasp run \\\n  --actions -\n\
                curl x; grasp serve --actions 'a b' &\n```\n```json\ngrasp not-shell\n```\n";
    let lines = shell_lines(page);
    assert_eq!(lines.len(), 3, "{lines:?}");
    assert_eq!(lines[1].0, 4);
    let all: Vec<Vec<String>> = lines
        .iter()
        .flat_map(|(_, l)| commands(&concrete(l)))
        .filter_map(|c| grasp_args(&c))
        .collect();
    let text: Vec<String> = all.iter().map(|c| c.join(" ")).collect();
    assert_eq!(
        text,
        [
            "grasp learn F --out D --mode episode",
            "grasp sim --out d",
            "grasp learn d/f --out o --actions-jsonl -",
            "grasp run --actions -",
            "grasp serve --actions a b",
        ]
    );
    // And a wrong flag is refused by the real definition.
    assert!(grasp_cli::check_args(["grasp", "learn", "f", "--out", "d", "--zetta", "3"]).is_err());
    assert!(grasp_cli::check_args(["grasp", "learn", "f", "--out", "d", "--zeta", "3"]).is_ok());
}

/// The grasp crates (`grasp-x` as `x`) that `package` depends on for building (normal and
/// build dependencies, not dev), from `cargo metadata` of `manifest`'s workspace.
fn grasp_deps(manifest: &Path) -> Vec<(String, Vec<String>)> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let o = std::process::Command::new(cargo)
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
        ])
        .arg("--manifest-path")
        .arg(manifest)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let meta: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    meta["packages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let mut deps: Vec<String> = p["dependencies"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|d| d["kind"].as_str() != Some("dev"))
                .filter_map(|d| d["name"].as_str())
                .filter(|n| n.starts_with("grasp-"))
                .map(|n| n.trim_start_matches("grasp-").to_string())
                .collect();
            deps.sort();
            deps.dedup();
            (p["name"].as_str().unwrap().to_string(), deps)
        })
        .collect()
}

/// ARCHITECTURE.md's "Crates by role" table: one row per crate of the workspace (and the
/// Python package), each row's "depends on" column the crate's grasp dependencies as
/// `cargo metadata` gives them (`all`: every crate of the workspace another one builds with).
#[test]
fn the_architecture_crate_table_is_cargo_metadata() {
    let root = workspace();
    let text = std::fs::read_to_string(root.join("ARCHITECTURE.md")).unwrap();
    let section = text
        .split("## Crates by role")
        .nth(1)
        .expect("ARCHITECTURE.md has a \"Crates by role\" section");
    let mut rows: Vec<(String, Vec<String>)> = Vec::new();
    for line in section.lines().skip_while(|l| !l.starts_with('|')) {
        if !line.starts_with('|') {
            break;
        }
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        // | role | `crate` (...) | job | depends on |
        let Some(name) = cells.get(2).and_then(|c| c.split('`').nth(1)) else {
            continue;
        };
        let deps_cell = cells[cells.len() - 2];
        let listed = deps_cell.split('(').next().unwrap_or("").trim();
        let mut deps: Vec<String> = match listed {
            "none" => Vec::new(),
            _ => listed
                .split(',')
                .map(|d| d.trim().to_string())
                .filter(|d| !d.is_empty())
                .collect(),
        };
        deps.sort();
        rows.push((name.to_string(), deps));
    }
    let mut actual = grasp_deps(&root.join("Cargo.toml"));
    // `all`: every crate of the workspace that some crate builds with (a dev-only crate,
    // such as the tests' support, is not a library of the binary).
    let mut libraries: Vec<String> = actual.iter().flat_map(|(_, d)| d.clone()).collect();
    libraries.sort();
    libraries.dedup();
    libraries.retain(|n| n != "cli");
    actual.extend(grasp_deps(&root.join("python/Cargo.toml")));
    let mut problems = Vec::new();
    for (name, deps) in &actual {
        match rows.iter().find(|(n, _)| n == name) {
            None => problems.push(format!("{name}: no row in the crate table")),
            Some((_, listed)) => {
                let listed = if listed == &["all".to_string()] {
                    libraries.clone()
                } else {
                    listed.clone()
                };
                if &listed != deps {
                    problems.push(format!(
                        "{name}: the table says it depends on {listed:?}, cargo metadata {deps:?}"
                    ));
                }
            }
        }
    }
    for (name, _) in &rows {
        if !actual.iter().any(|(n, _)| n == name) {
            problems.push(format!(
                "{name}: a row for a crate that is not in the workspace"
            ));
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

/// The code spans of a page's prose (`grasp learn --timeline`), outside fenced blocks.
fn inline_spans(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let mut fenced = false;
    for (i, line) in text.lines().enumerate() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if fenced {
            continue;
        }
        // Double backticks (``a `b` c``) enclose spans with backticks: skip those lines'
        // spans rather than misread them.
        if line.contains("``") {
            continue;
        }
        let parts: Vec<&str> = line.split('`').collect();
        for span in parts.iter().skip(1).step_by(2) {
            out.push((i + 1, span.to_string()));
        }
    }
    out
}

/// The flags a prose mention names that its subcommand does not have: `grasp bank serve
/// --sim` is looked up in `bank serve`'s flags; words that are not flags are not checked
/// (a mention is often a fragment without its required arguments).
fn unknown_flags(cmd: &clap::Command, words: &[&str]) -> Result<Vec<String>, String> {
    let mut at = cmd.clone();
    let mut path = vec!["grasp".to_string()];
    let mut rest = words;
    while let Some((w, tail)) = rest.split_first() {
        match at.find_subcommand(w) {
            Some(sub) => {
                path.push(w.to_string());
                at = sub.clone();
                rest = tail;
            }
            None => break,
        }
    }
    if path.len() == 1 {
        return Err(format!(
            "`{}`: no such subcommand",
            words.first().unwrap_or(&"")
        ));
    }
    let known: Vec<String> = at
        .get_arguments()
        .filter_map(|a| a.get_long().map(String::from))
        .chain(["help".to_string(), "version".to_string()])
        .collect();
    Ok(rest
        .iter()
        .filter_map(|w| w.strip_prefix("--"))
        .map(|w| w.split('=').next().unwrap_or(w))
        .filter(|w| !w.is_empty() && !known.iter().any(|k| k == w))
        .map(|w| format!("{}: no flag --{w}", path.join(" ")))
        .collect())
}

#[test]
fn every_flag_the_guides_prose_names_exists() {
    let cmd = grasp_cli::command();
    let mut checked = 0;
    let mut failures = Vec::new();
    for (name, text) in page_texts() {
        for (line_no, span) in inline_spans(&text) {
            let concrete = concrete(&span);
            let words: Vec<&str> = concrete.split_whitespace().collect();
            // `grasp` alone is the command or the package, not a command line.
            let ["grasp", sub @ ..] = words.as_slice() else {
                continue;
            };
            if sub.is_empty() {
                continue;
            }
            // `grasp bench stream|sweep|...` names several subcommands: take each.
            let first = sub.first().copied().unwrap_or("");
            for alt in first.split('|') {
                let mut w = vec![alt];
                w.extend_from_slice(sub.get(1..).unwrap_or(&[]));
                checked += 1;
                match unknown_flags(&cmd, &w) {
                    Ok(bad) => failures.extend(
                        bad.into_iter()
                            .map(|b| format!("{name}:{line_no}: `{span}`: {b}")),
                    ),
                    Err(e) => failures.push(format!("{name}:{line_no}: `{span}`: {e}")),
                }
            }
        }
    }
    assert!(
        checked >= 50,
        "only {checked} grasp mentions found in the guide's prose"
    );
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn a_misspelt_flag_or_subcommand_in_prose_is_found() {
    let cmd = grasp_cli::command();
    assert_eq!(unknown_flags(&cmd, &["learn", "--timeline"]), Ok(vec![]));
    assert_eq!(unknown_flags(&cmd, &["bank", "serve", "--sim"]), Ok(vec![]));
    assert_eq!(
        unknown_flags(&cmd, &["learn", "--timelines"]),
        Ok(vec!["grasp learn: no flag --timelines".to_string()])
    );
    assert!(unknown_flags(&cmd, &["lern"]).is_err());
}
