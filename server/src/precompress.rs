//! Precompression of the built web app: every compressible file of `dist/` gets a brotli
//! (`NAME.br`, quality 11) and a gzip (`NAME.gz`, level 9) sibling, which `ServeDir` sends to
//! browsers that accept them. Deterministic (the same file gives the same bytes) and incremental:
//! a sibling carries its source's modification time, and is rewritten only when that differs
//! (`trunk build` replaces `dist/`, so a new build is compressed once, on the next start).

use std::fs::{self, File};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::SystemTime;

/// Files smaller than this are sent as they are (or compressed on the fly).
pub const MIN_SIZE: u64 = 1024;
/// Brotli quality of the precompressed files (the maximum).
pub const BROTLI_QUALITY: i32 = 11;
/// Brotli window (log2 bytes): 16 MiB, so long repeats in the wasm modules are found.
pub const BROTLI_LGWIN: i32 = 24;

/// Extensions (lower case) of the files worth compressing: text, WebAssembly, model weights.
const COMPRESSIBLE: &[&str] = &[
    "html", "htm", "js", "mjs", "css", "wasm", "json", "jsonl", "srm", "svg", "txt", "map", "toml", "csv", "xml",
];

/// A precompressed encoding.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Encoding {
    /// Brotli, `NAME.br`.
    Brotli,
    /// Gzip, `NAME.gz`.
    Gzip,
}

impl Encoding {
    /// Both, in the order they are written.
    pub const ALL: [Self; 2] = [Self::Brotli, Self::Gzip];

    /// The sibling's file-name suffix.
    pub fn suffix(self) -> &'static str {
        match self {
            Self::Brotli => "br",
            Self::Gzip => "gz",
        }
    }
}

/// One sibling to (re)write.
#[derive(Debug, Clone)]
pub struct Job {
    /// The file to compress.
    pub source: PathBuf,
    /// Its size in bytes.
    pub size: u64,
    /// The encoding to write.
    pub encoding: Encoding,
}

/// The precompressed siblings of one directory, as found or written.
#[derive(Debug, Clone, Default)]
pub struct Report {
    /// Siblings written by this run.
    pub written: usize,
    /// Siblings not written because they would not be smaller than their source.
    pub not_smaller: usize,
}

/// Why precompression failed.
#[derive(Debug, thiserror::Error)]
#[error("cannot precompress {}: {source}", path.display())]
pub struct PrecompressError {
    /// The file or directory concerned.
    pub path: PathBuf,
    /// What went wrong.
    pub source: std::io::Error,
}

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> PrecompressError + '_ {
    move |source| PrecompressError {
        path: path.to_owned(),
        source,
    }
}

/// The sibling of `source` for `encoding` (`app.wasm` → `app.wasm.br`).
pub fn sibling(source: &Path, encoding: Encoding) -> PathBuf {
    let mut name = source.as_os_str().to_owned();
    name.push(".");
    name.push(encoding.suffix());
    PathBuf::from(name)
}

fn is_compressible(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| COMPRESSIBLE.contains(&e.to_ascii_lowercase().as_str()))
}

fn files_under(dir: &Path, out: &mut Vec<PathBuf>) -> Result<(), PrecompressError> {
    for entry in fs::read_dir(dir).map_err(io_error(dir))? {
        let entry = entry.map_err(io_error(dir))?;
        let path = entry.path();
        let kind = entry.file_type().map_err(io_error(&path))?;
        if kind.is_dir() {
            files_under(&path, out)?;
        } else if kind.is_file() {
            out.push(path);
        }
    }
    Ok(())
}

/// The siblings under `dir` that are missing or out of date (their modification time differs
/// from their source's), largest source first.
pub fn plan(dir: &Path) -> Result<Vec<Job>, PrecompressError> {
    let mut files = Vec::new();
    files_under(dir, &mut files)?;
    files.sort();
    let mut jobs = Vec::new();
    for source in files.into_iter().filter(|p| is_compressible(p)) {
        let meta = fs::metadata(&source).map_err(io_error(&source))?;
        if meta.len() < MIN_SIZE {
            continue;
        }
        let modified = meta.modified().map_err(io_error(&source))?;
        for encoding in Encoding::ALL {
            let current = fs::metadata(sibling(&source, encoding))
                .and_then(|m| m.modified())
                .is_ok_and(|t| t == modified);
            if !current {
                jobs.push(Job {
                    source: source.clone(),
                    size: meta.len(),
                    encoding,
                });
            }
        }
    }
    jobs.sort_by_key(|j| std::cmp::Reverse(j.size));
    Ok(jobs)
}

/// `data` compressed with `encoding` at the settings above.
pub fn compress(data: &[u8], encoding: Encoding) -> std::io::Result<Vec<u8>> {
    let mut out = Vec::with_capacity(data.len() / 3);
    match encoding {
        Encoding::Brotli => {
            let params = brotli::enc::BrotliEncoderParams {
                quality: BROTLI_QUALITY,
                lgwin: BROTLI_LGWIN,
                size_hint: data.len(),
                ..Default::default()
            };
            brotli::BrotliCompress(&mut &data[..], &mut out, &params)?;
        }
        Encoding::Gzip => {
            // No file name and modification time 0 in the header: the same input, the same bytes.
            let mut gz = flate2::GzBuilder::new().write(&mut out, flate2::Compression::best());
            gz.write_all(data)?;
            gz.finish()?;
        }
    }
    Ok(out)
}

/// Writes one sibling: compressed into a temporary file that takes the source's modification
/// time, then renamed into place (a server never sends a half-written file). Returns false when
/// the compressed form would not be smaller (and removes an outdated sibling).
fn run_job(job: &Job) -> Result<bool, PrecompressError> {
    let target = sibling(&job.source, job.encoding);
    let data = fs::read(&job.source).map_err(io_error(&job.source))?;
    let modified: SystemTime = fs::metadata(&job.source)
        .and_then(|m| m.modified())
        .map_err(io_error(&job.source))?;
    let packed = compress(&data, job.encoding).map_err(io_error(&job.source))?;
    if packed.len() >= data.len() {
        match fs::remove_file(&target) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(io_error(&target)(e)),
        }
        return Ok(false);
    }
    let mut tmp = target.as_os_str().to_owned();
    tmp.push(format!(".tmp-{}", std::process::id()));
    let tmp = PathBuf::from(tmp);
    let write = || -> std::io::Result<()> {
        let mut file = File::create(&tmp)?;
        file.write_all(&packed)?;
        file.set_modified(modified)?;
        drop(file);
        fs::rename(&tmp, &target)
    };
    write().map_err(|e| {
        let _ = fs::remove_file(&tmp);
        io_error(&target)(e)
    })?;
    Ok(true)
}

/// Runs `jobs` on `threads` threads (at least one); stops at the first error.
pub fn run(jobs: &[Job], threads: usize) -> Result<Report, PrecompressError> {
    let next = AtomicUsize::new(0);
    let report = Mutex::new(Report::default());
    let failure: Mutex<Option<PrecompressError>> = Mutex::new(None);
    std::thread::scope(|scope| {
        for _ in 0..threads.clamp(1, jobs.len().max(1)) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(job) = jobs.get(i) else { return };
                    if failure.lock().unwrap_or_else(|p| p.into_inner()).is_some() {
                        return;
                    }
                    let outcome = run_job(job);
                    let mut report = report.lock().unwrap_or_else(|p| p.into_inner());
                    match outcome {
                        Ok(true) => report.written += 1,
                        Ok(false) => report.not_smaller += 1,
                        Err(e) => {
                            failure.lock().unwrap_or_else(|p| p.into_inner()).get_or_insert(e);
                            return;
                        }
                    }
                }
            });
        }
    });
    match failure.into_inner().unwrap_or_else(|p| p.into_inner()) {
        Some(e) => Err(e),
        None => Ok(report.into_inner().unwrap_or_else(|p| p.into_inner())),
    }
}

/// Brings every sibling under `dir` up to date with all available cores.
pub fn precompress_dir(dir: &Path) -> Result<Report, PrecompressError> {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    run(&plan(dir)?, threads)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Read;

    fn text(n: usize) -> Vec<u8> {
        (0..n).map(|i| b"scene graph risk "[i % 17]).collect()
    }

    #[test]
    fn both_encodings_round_trip() {
        let data = text(50_000);
        let mut back = Vec::new();
        brotli::BrotliDecompress(&mut &compress(&data, Encoding::Brotli).unwrap()[..], &mut back).unwrap();
        assert_eq!(back, data);
        let gz = compress(&data, Encoding::Gzip).unwrap();
        let mut back = Vec::new();
        flate2::read::GzDecoder::new(&gz[..]).read_to_end(&mut back).unwrap();
        assert_eq!(back, data);
        assert_eq!(gz, compress(&data, Encoding::Gzip).unwrap(), "deterministic");
    }

    #[test]
    fn a_second_run_finds_nothing_to_do_until_the_source_changes() {
        let dir = tempfile::tempdir().unwrap();
        fs::create_dir(dir.path().join("models")).unwrap();
        fs::write(dir.path().join("index.html"), text(4000)).unwrap();
        fs::write(dir.path().join("models/default.srm"), text(9000)).unwrap();
        fs::write(dir.path().join("tiny.js"), b"let a = 1;").unwrap();
        fs::write(dir.path().join("photo.png"), text(9000)).unwrap();
        let jobs = plan(dir.path()).unwrap();
        assert_eq!(jobs.len(), 4, "two files, two encodings each: {jobs:?}");
        assert_eq!(jobs[0].source, dir.path().join("models/default.srm"), "largest first");
        assert_eq!(run(&jobs, 2).unwrap().written, 4);
        assert!(sibling(&dir.path().join("index.html"), Encoding::Brotli).exists());
        assert!(!dir.path().join("tiny.js.br").exists());
        assert!(plan(dir.path()).unwrap().is_empty());
        std::thread::sleep(std::time::Duration::from_millis(20));
        fs::write(dir.path().join("index.html"), text(5000)).unwrap();
        let again = plan(dir.path()).unwrap();
        assert_eq!(again.len(), 2);
        assert!(again.iter().all(|j| j.source.ends_with("index.html")));
    }

    #[test]
    fn a_missing_directory_is_a_clear_error() {
        let err = precompress_dir(Path::new("/no/such/dist")).unwrap_err();
        assert!(
            err.to_string().starts_with("cannot precompress /no/such/dist: "),
            "{err}"
        );
    }
}
