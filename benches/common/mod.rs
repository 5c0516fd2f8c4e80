//! What the benchmarks share: the packings stored in `benches/data/`.

use cohpack::io::snapshot;
use cohpack::model::Packing;
use std::path::Path;

/// Load a gzipped snapshot from `benches/data/` (`None`, with a line on stderr, if it cannot be read).
pub fn load(name: &str) -> Option<Packing> {
    use std::io::Read;
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("benches/data")
        .join(name);
    let mut json = Vec::new();
    let read = std::fs::File::open(&path)
        .and_then(|f| flate2::read::GzDecoder::new(f).read_to_end(&mut json));
    if let Err(e) = read {
        eprintln!("skipping {}: {e}", path.display());
        return None;
    }
    let data: snapshot::SnapshotData = serde_json::from_slice(&json).ok()?;
    data.into_packing(&path.display().to_string()).ok()
}
