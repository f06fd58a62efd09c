//! One walk of the traversal benchmark's rays, for profiles and A/B timings:
//! `cargo run --release -p multibounce-render --example walk -- [PASSES] [primary|secondary]`
//! prints the best of `PASSES` (default 5) passes in million rays per second for the walk
//! this CPU gets (each ray's nearest hit, `traversal::shoot`). Unlike the benchmark it
//! builds one tree and runs one walk, so `valgrind --tool=callgrind
//! --toggle-collect='*traversal*shoot*'` counts the instructions of one pass alone.

use multibounce_render::traversal;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let passes = match args.get(1).map(|a| a.parse::<usize>()) {
        None => 5,
        Some(Ok(n)) if n > 0 => n,
        Some(_) => {
            eprintln!("walk: PASSES must be a positive whole number (usage: walk [PASSES] [primary|secondary])");
            std::process::exit(2);
        }
    };
    let only = args.get(2).map(String::as_str);
    if only.is_some_and(|o| o != "primary" && o != "secondary") {
        eprintln!("walk: the rays are `primary` or `secondary`");
        std::process::exit(2);
    }
    let s = traversal::Setup::new(8, 1024);
    println!("{} triangles; BVH build {:.2} s (one thread)", s.triangles.len(), s.build_seconds);
    for (which, rays) in [("primary", &s.primary), ("secondary", &s.secondary)] {
        if only.is_some_and(|o| o != which) {
            continue;
        }
        let (mut best, mut hits) = (f64::INFINITY, 0);
        for _ in 0..passes {
            let (secs, h, _) = traversal::shoot(&s.bvh, rays);
            (best, hits) = (best.min(secs), h);
        }
        println!(
            "{which} ({}): {} rays, {hits} hits, {:.2} M rays/s",
            s.bvh.simd().name(),
            rays.len(),
            rays.len() as f64 / best / 1e6
        );
    }
}
