//! Arbitrary bytes → one shard directory (`manifest.json`, `episodes.csv`, `timings.csv`, cut
//! at 0xFF bytes) → `merge`: no panic, no allocation beyond the manifest's bounded claims, and
//! either a typed error with nothing written or a merge of a shard that passed every check.
#![no_main]
use cisense_sim_host::eval::output::merge;
use libfuzzer_sys::fuzz_target;
use std::path::PathBuf;
use std::sync::OnceLock;

fn root() -> &'static PathBuf {
    static ROOT: OnceLock<PathBuf> = OnceLock::new();
    ROOT.get_or_init(|| {
        let p = std::env::temp_dir().join(format!("cisense-fuzz-merge-{}", std::process::id()));
        std::fs::create_dir_all(p.join("shard")).expect("scratch dir");
        p
    })
}

fuzz_target!(|data: &[u8]| {
    let mut parts = data.splitn(3, |&b| b == 0xFF);
    let manifest = parts.next().unwrap_or_default();
    let episodes = parts.next().unwrap_or_default();
    let timings = parts.next().unwrap_or_default();
    let shard = root().join("shard");
    let out = root().join("out");
    let _ = std::fs::remove_dir_all(&out);
    for (name, bytes) in [
        ("manifest.json", manifest),
        ("episodes.csv", episodes),
        ("timings.csv", timings),
    ] {
        std::fs::write(shard.join(name), bytes).expect("write scratch shard");
    }
    match merge(&[shard], &out) {
        Ok(m) => assert_eq!(m.shard.count, 1),
        Err(_) => assert!(
            !out.join("manifest.json").exists(),
            "a refused merge left a manifest"
        ),
    }
});
