//! Tidy CSV files and atomic file writing.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::metrics::{EpisodeRecord, Summary};

/// A number with `d` decimals; empty for NaN and infinities.
pub use crane_core::cells::num;

/// The bytes of a CSV table: `header`, then `rows` (tables whose columns are only known
/// at run time; records go through [`crate::table::table_bytes`]).
pub(crate) fn csv_bytes(
    header: &[&str],
    rows: impl Iterator<Item = Vec<String>>,
) -> std::io::Result<Vec<u8>> {
    let header: Vec<String> = header.iter().map(|h| (*h).to_string()).collect();
    crate::table::write_rows(&header, rows.map(Ok)).map_err(std::io::Error::other)
}

/// The bytes of `episodes.csv`: a row per record, its columns [`EpisodeRecord`]'s
/// fields.
pub fn episodes_csv(records: &[EpisodeRecord]) -> std::io::Result<Vec<u8>> {
    crate::table::table_bytes(records).map_err(std::io::Error::other)
}

/// The bytes of `summary.csv`: a row per summary, its columns [`Summary`]'s fields.
pub fn summary_csv(summaries: &[Summary]) -> std::io::Result<Vec<u8>> {
    crate::table::table_bytes(summaries).map_err(std::io::Error::other)
}

/// The bytes of the CSV file `file`, or the error naming it.
pub(crate) fn csv(
    file: &'static str,
    bytes: std::io::Result<Vec<u8>>,
) -> Result<Vec<u8>, crate::BenchError> {
    bytes.map_err(|source| crate::BenchError::Csv { file, source })
}

/// Writes the queued files into `out`.
pub(crate) fn commit(files: PendingFiles, out: &Path) -> Result<Vec<PathBuf>, crate::BenchError> {
    files.commit().map_err(|source| crate::BenchError::Write {
        dir: out.to_path_buf(),
        source,
    })
}

/// Files to write, collected first and then written together.
#[derive(Debug, Default)]
pub struct PendingFiles {
    files: Vec<(PathBuf, Vec<u8>)>,
}

impl PendingFiles {
    /// Queues `bytes` for `path`.
    pub fn add(&mut self, path: PathBuf, bytes: Vec<u8>) {
        self.files.push((path, bytes));
    }

    /// Writes every file to a temporary name beside it, then renames them all into
    /// place: an error before the renames leaves every existing file untouched.
    pub fn commit(self) -> std::io::Result<Vec<PathBuf>> {
        let mut temps = Vec::new();
        for (path, bytes) in &self.files {
            if let Some(dir) = path.parent() {
                std::fs::create_dir_all(dir)?;
            }
            let tmp = temp_name(path);
            let result = std::fs::File::create(&tmp).and_then(|mut f| {
                f.write_all(bytes)?;
                f.sync_all()
            });
            if let Err(e) = result {
                for t in &temps {
                    let _ = std::fs::remove_file(t);
                }
                let _ = std::fs::remove_file(&tmp);
                return Err(e);
            }
            temps.push(tmp);
        }
        let mut written = Vec::new();
        for ((path, _), tmp) in self.files.iter().zip(&temps) {
            std::fs::rename(tmp, path)?;
            written.push(path.clone());
        }
        Ok(written)
    }
}

fn temp_name(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}

/// The git revision of the working tree, with `-dirty` when it has changes.
pub fn git_revision() -> String {
    let run = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    match run(&["rev-parse", "HEAD"]) {
        Some(rev) => {
            let dirty = run(&["status", "--porcelain", "--untracked-files=no"])
                .is_some_and(|s| !s.is_empty());
            if dirty { format!("{rev}-dirty") } else { rev }
        }
        None => "unknown".into(),
    }
}
