//! Parallel, thread-count-invariant Monte Carlo estimates: the work is cut into fixed
//! chunks, chunk `i` draws from stream `(seed, i)`, and chunks are merged in order.

use glam::Vec3;
use indicatif::{ProgressBar, ProgressStyle};
use multibounce::Bsdf;
use multibounce::estimate::{Accumulator, Estimate, albedo_into, eval_into};
use multibounce::sampling::stream;
use rayon::prelude::*;

const CHUNK: u64 = 16_384;

/// What to estimate.
#[derive(Clone, Copy)]
pub enum Job {
    Albedo { wi: Vec3 },
    Eval { wi: Vec3, wo: Vec3 },
}

/// Runs `samples` samples of `job` for `brdf`, split by `orders` bounce counts.
pub fn run(brdf: &dyn Bsdf, job: Job, samples: u64, orders: usize, seed: u64, progress: &ProgressBar) -> Estimate {
    let chunks = samples.div_ceil(CHUNK);
    let parts: Vec<Accumulator> = (0..chunks)
        .into_par_iter()
        .map(|i| {
            let n = CHUNK.min(samples - i * CHUNK);
            let mut rng = stream(seed, i);
            let mut acc = Accumulator::new(orders);
            match job {
                Job::Albedo { wi } => albedo_into(brdf, wi, n, &mut rng, &mut acc),
                Job::Eval { wi, wo } => eval_into(brdf, wi, wo, n, &mut rng, &mut acc),
            }
            progress.inc(n);
            acc
        })
        .collect();
    let mut total = Accumulator::new(orders);
    parts.iter().for_each(|p| total.merge(p));
    total.estimate()
}

/// The directional albedo of `brdf` for light arriving from `wi`, with its reflected and
/// transmitted parts: `[total, reflection, transmission]` (for a reflection-only model the
/// transmission is zero).
pub fn albedo_split(
    brdf: &dyn Bsdf,
    wi: Vec3,
    samples: u64,
    orders: usize,
    seed: u64,
    progress: &ProgressBar,
) -> [Estimate; 3] {
    let chunks = samples.div_ceil(CHUNK);
    let parts: Vec<[Accumulator; 3]> = (0..chunks)
        .into_par_iter()
        .map(|i| {
            let n = CHUNK.min(samples - i * CHUNK);
            let mut rng = stream(seed, i);
            let acc = multibounce::estimate::albedo_split(brdf, wi, n, orders, &mut rng);
            progress.inc(n);
            acc
        })
        .collect();
    let mut total = [Accumulator::new(orders), Accumulator::new(orders), Accumulator::new(orders)];
    for p in &parts {
        for (t, q) in total.iter_mut().zip(p) {
            t.merge(q);
        }
    }
    total.map(|t| t.estimate())
}

/// A progress bar on stderr.
///
/// When stderr is not a terminal (redirected, piped, CI) the bar is hidden and one line
/// says what starts, so that a long command's log shows its stages.
pub fn progress(len: u64, what: &str) -> ProgressBar {
    if !std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        eprintln!("{what}: {len} steps");
    }
    let bar = ProgressBar::new(len);
    if let Ok(style) = ProgressStyle::with_template("{msg:>12} [{bar:40}] {percent:>3}% {elapsed}/{duration}") {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_message(what.to_string());
    bar
}
