//! Stable regression test of the fuzz targets (docs/fuzzing.md): every committed seed and
//! crash reproducer under `fuzz/seeds/<target>/` and `fuzz/regressions/<target>/` is replayed
//! through its target, then a fixed-seed batch of cheap mutations of the seeds. CI runs this
//! with the other tests; the fuzzers themselves (`cargo xtask fuzz`) need nightly.

use std::path::{Path, PathBuf};
use vguide_fuzz_targets::{TARGETS, Target};

/// Mutations per target (a few seconds in all in a debug build).
const MUTATIONS_PER_TARGET: usize = 4000;

fn fuzz_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../fuzz")
}

fn inputs(target: &str) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    for kind in ["seeds", "regressions"] {
        let dir = fuzz_dir().join(kind).join(target);
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in entries.flatten() {
            let path = e.path();
            if path.is_file() {
                let bytes = std::fs::read(&path).expect("a readable corpus file");
                out.push((path, bytes));
            }
        }
    }
    out.sort();
    out
}

fn check(t: &Target, what: &str, bytes: &[u8]) {
    if let Err(f) = (t.run)(bytes) {
        panic!("target {}: {what}: {f}", t.name);
    }
}

#[test]
fn every_seed_and_reproducer_passes() {
    for t in &TARGETS {
        let files = inputs(t.name);
        assert!(!files.is_empty(), "no seeds for target {}", t.name);
        for (path, bytes) in &files {
            check(t, &path.display().to_string(), bytes);
        }
    }
}

/// xorshift64*: deterministic, no dependency.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// Tokens that make a JSON or XML mutation interesting.
const TOKENS: [&[u8]; 12] = [
    b"0", b"-", b"1e308", b"1e-320", b"0.5", b"-0", b"null", b"[]", b"{}", b"\"", b"<", b"9",
];

fn mutate(rng: &mut Rng, seed: &[u8]) -> Vec<u8> {
    let mut v = seed.to_vec();
    for _ in 0..1 + rng.below(4) {
        let at = rng.below(v.len() + 1);
        match rng.below(4) {
            0 if at < v.len() => v[at] = rng.next() as u8,
            1 if at < v.len() => {
                let end = (at + 1 + rng.below(8)).min(v.len());
                v.drain(at..end);
            }
            2 => {
                let tok = TOKENS[rng.below(TOKENS.len())];
                v.splice(at..at, tok.iter().copied());
            }
            _ => v.push(rng.next() as u8),
        }
    }
    v
}

#[test]
fn fixed_seed_mutations_pass() {
    let mut failures = Vec::new();
    for (k, t) in TARGETS.iter().enumerate() {
        let seeds = inputs(t.name);
        let mut rng = Rng(0x9E37_79B9_7F4A_7C15 ^ k as u64);
        for i in 0..MUTATIONS_PER_TARGET {
            let (path, seed) = &seeds[rng.below(seeds.len())];
            let bytes = mutate(&mut rng, seed);
            if let Err(f) = (t.run)(&bytes) {
                failures.push(format!(
                    "target {} (K={k}), mutation N={i} of {}: {f}",
                    t.name,
                    path.display()
                ));
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} failures (write one out with `K=… N=… OUT=… cargo test -p vguide-fuzz-targets \\
         --test replay dump_mutation -- --ignored`):\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// Writes mutation `N` of target `K` to `$OUT` (to turn a failing mutation into a reproducer).
#[test]
#[ignore]
fn dump_mutation() {
    let env = |k: &str| std::env::var(k).unwrap_or_default();
    let (k, n): (usize, usize) = (env("K").parse().unwrap(), env("N").parse().unwrap());
    let t = &TARGETS[k];
    let seeds = inputs(t.name);
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15 ^ k as u64);
    for i in 0..=n {
        let (_, seed) = &seeds[rng.below(seeds.len())];
        let bytes = mutate(&mut rng, seed);
        if i == n {
            std::fs::write(env("OUT"), &bytes).unwrap();
        }
    }
}
