//! Every relative link in the project's Markdown (README.md, docs/*.md, the crates'
//! README.md files and every README.md under results/) names a file or directory that
//! exists, and a `#anchor` into a Markdown file names one of its headings.
//!
//! Links are found by a small parser of the two forms the documents use: inline links
//! and images, `[text](target)` and `![alt](target)`, and reference definitions,
//! `[label]: target`. Fenced code blocks and code spans are skipped, and so are links
//! with a scheme (`https:`, `mailto:`, ...). Anchors follow GitHub's heading ids: the
//! heading's text lowercased, spaces turned into hyphens, punctuation other than `-` and
//! `_` dropped, and `-1`, `-2`, ... added to repeats.

use std::collections::BTreeSet;
use std::fs;
use std::path::{Component, Path, PathBuf};

/// A link as written in a document: its line (1-based) and its target.
#[derive(Debug, PartialEq)]
struct Link {
    line: usize,
    target: String,
}

/// The repository root (the root package's directory).
fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The Markdown files whose links are checked, relative to the root, sorted.
fn documents(root: &Path) -> Vec<PathBuf> {
    let mut docs = vec![PathBuf::from("README.md")];
    for dir in ["docs", "crates"] {
        let Ok(entries) = fs::read_dir(root.join(dir)) else {
            continue;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            if dir == "docs" && path.extension().is_some_and(|e| e == "md") {
                docs.push(PathBuf::from(dir).join(entry.file_name()));
            }
            if dir == "crates" && path.join("README.md").is_file() {
                docs.push(PathBuf::from(dir).join(entry.file_name()).join("README.md"));
            }
        }
    }
    readmes_under(root, Path::new("results"), &mut docs);
    docs.sort();
    docs
}

/// Every `README.md` under `dir` (relative to `root`), at any depth.
fn readmes_under(root: &Path, dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = fs::read_dir(root.join(dir)) else {
        return;
    };
    for entry in entries.flatten() {
        let rel = dir.join(entry.file_name());
        let Ok(kind) = entry.file_type() else {
            continue;
        };
        if kind.is_dir() {
            readmes_under(root, &rel, out);
        } else if entry.file_name() == "README.md" {
            out.push(rel);
        }
    }
}

/// A fence line's character and length (three or more backticks or tildes after at
/// most three spaces), or `None`.
fn fence(line: &str) -> Option<(char, usize)> {
    let indent = line.len() - line.trim_start_matches(' ').len();
    if indent > 3 {
        return None;
    }
    let rest = &line[indent..];
    let c = rest.chars().next()?;
    if c != '`' && c != '~' {
        return None;
    }
    let n = rest.chars().take_while(|&x| x == c).count();
    (n >= 3).then_some((c, n))
}

/// Whether `line` closes the fence `open`: the same character, at least as many, and
/// nothing after them.
fn closes(line: &str, open: (char, usize)) -> bool {
    fence(line).is_some_and(|(c, n)| c == open.0 && n >= open.1)
        && line.trim().chars().all(|x| x == open.0)
}

/// Every line of the document, `None` for the fence lines and the lines between them.
fn prose_lines(text: &str) -> Vec<Option<&str>> {
    let mut open: Option<(char, usize)> = None;
    text.lines()
        .map(|line| {
            if let Some(f) = open {
                if closes(line, f) {
                    open = None;
                }
                return None;
            }
            if let Some(f) = fence(line) {
                open = Some(f);
                return None;
            }
            Some(line)
        })
        .collect()
}

/// The document's text outside fenced code blocks, as blocks of consecutive non-blank
/// lines, each with the line number of its first line. Code spans may run over line
/// breaks within a block, never across blocks, as in CommonMark.
fn blocks(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let mut current: Option<(usize, String)> = None;
    for (i, line) in prose_lines(text).into_iter().enumerate() {
        let Some(line) = line.filter(|l| !l.trim().is_empty()) else {
            out.extend(current.take());
            continue;
        };
        match &mut current {
            Some((_, block)) => {
                block.push('\n');
                block.push_str(line);
            }
            None => current = Some((i + 1, line.to_string())),
        }
    }
    out.extend(current);
    out
}

/// `block` with every code span's content (and its backticks) replaced by spaces, so
/// that byte offsets and line breaks stay where they were. A run of backticks with no
/// closing run of the same length is literal text.
fn without_code_spans(block: &str) -> String {
    let bytes = block.as_bytes();
    let mut out = bytes.to_vec();
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] != b'`' {
            i += 1;
            continue;
        }
        let run = bytes[i..].iter().take_while(|&&b| b == b'`').count();
        let mut j = i + run;
        let mut close = None;
        while j < bytes.len() {
            if bytes[j] == b'`' {
                let n = bytes[j..].iter().take_while(|&&b| b == b'`').count();
                if n == run {
                    close = Some(j + n);
                    break;
                }
                j += n;
            } else {
                j += 1;
            }
        }
        match close {
            Some(end) => {
                for b in &mut out[i..end] {
                    if *b != b'\n' {
                        *b = b' ';
                    }
                }
                i = end;
            }
            None => i += run,
        }
    }
    // Only ASCII bytes were replaced by ASCII spaces, so the text is still UTF-8.
    String::from_utf8(out).expect("code spans blanked byte for byte")
}

/// The target of an inline link whose `(` is at `start`: `<...>` or up to the first
/// space or the `)` that balances the parentheses inside it.
fn inline_target(text: &str, start: usize) -> Option<String> {
    let rest = &text[start + 1..];
    let rest = rest.trim_start_matches([' ', '\n']);
    if let Some(inner) = rest.strip_prefix('<') {
        return inner.find('>').map(|end| inner[..end].to_string());
    }
    let mut depth = 0usize;
    for (k, c) in rest.char_indices() {
        match c {
            '(' => depth += 1,
            ')' if depth == 0 => return Some(rest[..k].to_string()),
            ')' => depth -= 1,
            ' ' | '\n' | '\t' => return Some(rest[..k].to_string()),
            _ => {}
        }
    }
    None
}

/// Every link of a Markdown document, in order.
fn links(text: &str) -> Vec<Link> {
    let mut out = Vec::new();
    for (first_line, block) in blocks(text) {
        let plain = without_code_spans(&block);
        let line_of = |offset: usize| first_line + plain[..offset].matches('\n').count();
        // Inline links and images: `](target)`.
        let mut from = 0;
        while let Some(k) = plain[from..].find("](") {
            let at = from + k + 1;
            if let Some(target) = inline_target(&plain, at) {
                out.push(Link {
                    line: line_of(at),
                    target,
                });
            }
            from = at + 1;
        }
        // Reference definitions: `[label]: target` at the start of a line.
        let mut offset = 0;
        for line in plain.split('\n') {
            let t = line.trim_start_matches(' ');
            if line.len() - t.len() <= 3
                && t.starts_with('[')
                && !t.starts_with("[^")
                && let Some(close) = t.find("]:")
            {
                let target = t[close + 2..].split_whitespace().next().unwrap_or("");
                let target = target.trim_start_matches('<').trim_end_matches('>');
                if !target.is_empty() {
                    out.push(Link {
                        line: line_of(offset),
                        target: target.to_string(),
                    });
                }
            }
            offset += line.len() + 1;
        }
    }
    out.sort_by_key(|l| l.line);
    out
}

/// Whether a target names something outside the repository: a scheme (`https:`,
/// `mailto:`, ...) before any `/`, `#` or `?`.
fn is_external(target: &str) -> bool {
    let head = target.split(['/', '#', '?']).next().unwrap_or("");
    head.contains(':')
}

/// `%XX` escapes decoded (a link to a file with a space in its name).
fn percent_decode(s: &str) -> String {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%'
            && i + 2 < bytes.len()
            && bytes[i + 1].is_ascii_hexdigit()
            && bytes[i + 2].is_ascii_hexdigit()
        {
            let hex = |b: u8| (b as char).to_digit(16).unwrap_or(0) as u8;
            out.push(hex(bytes[i + 1]) * 16 + hex(bytes[i + 2]));
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// GitHub's id of a heading: its text (code backticks and emphasis stars dropped)
/// lowercased, spaces as hyphens, other punctuation than `-` and `_` dropped.
fn slug(heading: &str) -> String {
    heading
        .chars()
        .filter(|c| *c != '`' && *c != '*')
        .flat_map(char::to_lowercase)
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
            _ => None,
        })
        .collect()
}

/// The ids of a Markdown document's ATX headings (outside code fences), repeats
/// numbered as GitHub numbers them.
fn anchors(text: &str) -> BTreeSet<String> {
    let mut ids = BTreeSet::new();
    for line in prose_lines(text).into_iter().flatten() {
        let t = line.trim_start_matches(' ');
        if line.len() - t.len() > 3 {
            continue;
        }
        let level = t.chars().take_while(|&c| c == '#').count();
        if !(1..=6).contains(&level) {
            continue;
        }
        let rest = &t[level..];
        if !(rest.is_empty() || rest.starts_with(' ')) {
            continue;
        }
        let text = rest.trim().trim_end_matches('#').trim_end();
        let base = slug(text);
        let mut id = base.clone();
        let mut k = 0;
        while ids.contains(&id) {
            k += 1;
            id = format!("{base}-{k}");
        }
        ids.insert(id);
    }
    ids
}

/// `path` with `.` and `..` components folded (without touching the file system), or
/// `None` when it climbs above its start.
fn normalise(path: &Path) -> Option<PathBuf> {
    let mut out = PathBuf::new();
    for c in path.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                if !out.pop() {
                    return None;
                }
            }
            Component::Normal(p) => out.push(p),
            Component::RootDir | Component::Prefix(_) => {}
        }
    }
    Some(out)
}

/// What is wrong with one link of the document `doc` (relative to `root`), if anything.
fn check(root: &Path, doc: &Path, doc_text: &str, target: &str) -> Option<String> {
    if target.is_empty() {
        return Some("empty link target".to_string());
    }
    if is_external(target) {
        return None;
    }
    let (path_part, anchor) = match target.split_once('#') {
        Some((p, a)) => (p, Some(a)),
        None => (target, None),
    };
    let path_part = path_part.split('?').next().unwrap_or("");
    let (file, text) = if path_part.is_empty() {
        (doc.to_path_buf(), Some(doc_text.to_string()))
    } else {
        let decoded = percent_decode(path_part);
        let joined = if let Some(from_root) = decoded.strip_prefix('/') {
            PathBuf::from(from_root)
        } else {
            doc.parent().unwrap_or(Path::new("")).join(&decoded)
        };
        let Some(rel) = normalise(&joined) else {
            return Some(format!("{target}: leaves the repository"));
        };
        let abs = root.join(&rel);
        if !abs.exists() {
            return Some(format!("{target}: {} does not exist", rel.display()));
        }
        let text = if rel.extension().is_some_and(|e| e == "md") && abs.is_file() {
            fs::read_to_string(&abs).ok()
        } else {
            None
        };
        (rel, text)
    };
    if let (Some(anchor), Some(text)) = (anchor, text)
        && !anchor.is_empty()
        && !anchors(&text).contains(&percent_decode(anchor).to_lowercase())
    {
        return Some(format!(
            "{target}: {} has no heading with the id `{anchor}`",
            file.display()
        ));
    }
    None
}

/// Every broken link of the document `doc` (relative to `root`), as `doc:line: why`.
fn broken_links(root: &Path, doc: &Path, text: &str) -> Vec<String> {
    links(text)
        .into_iter()
        .filter_map(|l| {
            check(root, doc, text, &l.target)
                .map(|why| format!("{}:{}: {why}", doc.display(), l.line))
        })
        .collect()
}

#[test]
fn every_relative_link_in_the_docs_resolves() {
    let root = root();
    let docs = documents(&root);
    for expected in [
        "README.md",
        "docs/experiments.md",
        "crates/crane-rrt/README.md",
    ] {
        assert!(
            docs.iter().any(|d| d == Path::new(expected)),
            "{expected} is not among the checked documents: {docs:?}"
        );
    }
    let mut broken = Vec::new();
    let mut checked = 0;
    for doc in &docs {
        let text = fs::read_to_string(root.join(doc)).expect("a readable document");
        checked += links(&text).len();
        broken.extend(broken_links(&root, doc, &text));
    }
    assert!(checked > 0, "no link found in {docs:?}");
    assert!(
        broken.is_empty(),
        "{} broken link(s):\n{}",
        broken.len(),
        broken.join("\n")
    );
}

#[test]
fn the_parser_finds_inline_links_images_and_definitions_outside_code() {
    let text = "\
# Title

See [usage](docs/usage.md) and ![plot](results/a b.png \"t\"),
[a link over
two lines](x/(y).md#part). `[not](code.md)` and ``[nor](this.md)``.

```sh
[inside](a/fence.md)
```

[ref]: docs/ref.md \"title\"
    [indented]: too/deep.md
";
    let found: Vec<(usize, String)> = links(text)
        .into_iter()
        .map(|l| (l.line, l.target))
        .collect();
    assert_eq!(
        found,
        vec![
            (3, "docs/usage.md".to_string()),
            (3, "results/a".to_string()),
            (5, "x/(y).md#part".to_string()),
            (11, "docs/ref.md".to_string()),
        ]
    );
}

#[test]
fn the_checker_reports_a_missing_file_and_a_missing_heading() {
    let root = root();
    let doc = Path::new("docs/some.md");
    let text = "\
## A heading, with `code`

[fine](../README.md) [here](#a-heading-with-code) [web](https://example.org/x.md)
[gone](../no/such/file.md) [nowhere](#no-such-heading) [up](../../outside.md)
[bad anchor](../README.md#no-such-heading-in-the-readme)
";
    let broken = broken_links(&root, doc, text);
    assert_eq!(broken.len(), 4, "{broken:#?}");
    assert!(broken[0].starts_with("docs/some.md:4: ../no/such/file.md"));
    assert!(broken[1].contains("#no-such-heading"));
    assert!(broken[2].contains("leaves the repository"));
    assert!(broken[3].starts_with("docs/some.md:5:"));
}

#[test]
fn heading_ids_follow_github() {
    let ids = anchors(
        "# 3D figures\n## `--traces all|failures|N`\n## Size\n## Size\n```\n# not a heading\n```\n",
    );
    let want: BTreeSet<String> = ["3d-figures", "--traces-allfailuresn", "size", "size-1"]
        .into_iter()
        .map(String::from)
        .collect();
    assert_eq!(ids, want);
}
