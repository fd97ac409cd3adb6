//! Similarity search and clustering at catalogue scale.
//!
//! `cargo bench --bench similar` (medians are the figures to quote).
//! - `describe_one`: the descriptor of one profile (250 points).
//! - `nearest_100k`: one find against 100 000 described profiles in memory (profile distance,
//!   rim-aligned with shifts, complete profiles with tails), the 10 nearest.
//! - `nearest_100k_sherd`: the same for a rimless sherd, which slides along every profile.
//! - `load_100k`: reading the 100 000 stored descriptors from a catalogue.
//! - `cluster_10k`: the 10 000 × 10 000 distance matrix and Ward's clustering.
//!
//! The profiles are random vessels of revolution (rim radius 40–150 mm, height 0.3–2.5 rim
//! radii, flat bases, bulges and necks), with rims and complete to the base centre.

use std::sync::OnceLock;

use sherd::similar::{
    Descriptor, DescriptorParams, DistanceParams, Linkage, ProfileShape, condensed_matrix,
    describe, distance, linkage, nearest,
};

fn main() {
    divan::main();
}

fn rnd(s: &mut u64) -> f64 {
    *s = s
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*s >> 11) as f64 / (1u64 << 53) as f64
}

fn profile(seed: u64) -> ProfileShape {
    let mut s = seed.wrapping_mul(0x9E3779B97F4A7C15) | 1;
    let rim = 40.0 + 110.0 * rnd(&mut s);
    let h = rim * (0.3 + 2.2 * rnd(&mut s));
    let b = rim * (0.3 + 0.5 * rnd(&mut s));
    let bulge = rim * 0.3 * (rnd(&mut s) - 0.3);
    let neck = rim * 0.1 * (rnd(&mut s) - 0.5);
    let mut outer = vec![[0.0, 0.0]];
    for i in 1..=50 {
        outer.push([b * i as f64 / 50.0, 0.0]);
    }
    for i in 1..=200 {
        let t = i as f64 / 200.0;
        let r = b
            + (rim - b) * t
            + bulge * (std::f64::consts::PI * t).sin()
            + neck * (2.0 * std::f64::consts::PI * t).sin();
        outer.push([r.max(1.0), h * t]);
    }
    ProfileShape {
        outer,
        inner: Vec::new(),
        mm_per_unit: Some(1.0),
        axis_known: true,
        rim: true,
        base_complete: true,
        drawn: false,
    }
}

fn descriptors(n: usize) -> Vec<Descriptor> {
    let p = DescriptorParams::default();
    (0..n)
        .map(|i| describe(&profile(i as u64), &p).expect("a profile"))
        .collect()
}

fn catalogue_100k() -> &'static Vec<Descriptor> {
    static D: OnceLock<Vec<Descriptor>> = OnceLock::new();
    D.get_or_init(|| descriptors(100_000))
}

#[divan::bench]
fn describe_one(bencher: divan::Bencher) {
    let s = profile(7);
    let p = DescriptorParams::default();
    bencher.bench(|| describe(divan::black_box(&s), &p).expect("a descriptor"));
}

#[divan::bench(sample_count = 10)]
fn nearest_100k(bencher: divan::Bencher) {
    let all = catalogue_100k();
    let q = describe(&profile(1_000_003), &DescriptorParams::default()).expect("a profile");
    let p = DistanceParams::default();
    bencher.bench(|| nearest(divan::black_box(&q), all, &p, 10, None).len());
}

#[divan::bench(sample_count = 5)]
fn nearest_100k_sherd(bencher: divan::Bencher) {
    let all = catalogue_100k();
    let mut s = profile(1_000_003);
    let top = s.outer.last().map_or(0.0, |q| q[1]);
    s.outer.retain(|q| q[1] > 0.3 * top && q[1] < 0.8 * top);
    s.rim = false;
    s.base_complete = false;
    let q = describe(&s, &DescriptorParams::default()).expect("a sherd");
    let p = DistanceParams::default();
    bencher.bench(|| nearest(divan::black_box(&q), all, &p, 10, None).len());
}

#[divan::bench(sample_count = 3)]
fn load_100k(bencher: divan::Bencher) {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let mut archive = sherd::catalogue::Archive::init(dir.path()).expect("an archive");
    let all = catalogue_100k();
    archive
        .transaction(|tx| -> Result<(), sherd::catalogue::CatalogueError> {
            for (i, d) in all.iter().enumerate() {
                let inv = format!("B-{i}");
                tx.execute(
                    "INSERT INTO finds (id, inventory_no, inventory_sort) VALUES (?1, ?2, ?2)",
                    rusqlite::params![i as i64 + 1, inv],
                )
                .expect("a find");
                sherd::catalogue::replace_descriptor(
                    tx,
                    i as i64 + 1,
                    "measure",
                    i as i64 + 1,
                    sherd::classify::DESCRIPTOR_METHOD,
                    "{}",
                    &d.to_bytes(),
                    "0",
                )?;
            }
            Ok(())
        })
        .expect("stored");
    bencher.bench_local(|| {
        sherd::classify::load_descriptors(divan::black_box(&archive))
            .expect("loaded")
            .ids
            .len()
    });
}

#[divan::bench(sample_count = 2)]
fn cluster_10k(bencher: divan::Bencher) {
    let all = &catalogue_100k()[..10_000];
    let p = DistanceParams::default();
    bencher.bench(|| {
        let m = condensed_matrix(all.len(), 10.0, |i, j| {
            distance(&all[i], &all[j], &p).unwrap_or(f64::INFINITY)
        });
        linkage(all.len(), m, Linkage::Ward)
            .expect("a dendrogram")
            .merges
            .len()
    });
}
