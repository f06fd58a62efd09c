//! `multibounce render`: loading and overriding the scene, rendering with progress and
//! Ctrl-C, writing the images (the state file is `state.rs`, the statistics `stats.rs`).

use indicatif::{ProgressBar, ProgressStyle};
use multibounce::bsdf::DEFAULT_MAX_BOUNCES;
use multibounce::models::{ModelKind, Options};
use multibounce::{Distribution, Microfacet};
use multibounce_cli::material::{
    ModelList, ModelOptions, parse_count, parse_distribution, parse_max_bounces, parse_model, parse_models,
};
use multibounce_cli::output::check_files;
use multibounce_render::builtin::{self, ModelChoice};
use multibounce_render::image_io::{self, Image};
use multibounce_render::{Conductor, Filter, FilterKind, PixelSampler, RenderSettings, Scene, Stats, pbrt};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

#[derive(clap::Args, Debug)]
pub struct RenderArgs {
    /// A built-in scene (spheres, furnace, paper, mis, glass) or a pbrt-v4 file.
    #[arg(long, default_value = "spheres")]
    pub scene: String,
    /// Conductor model for every metal (overrides the scene's choice): cui2023, heitz2016,
    /// bitterli2022, wang2022, single, kulla-conty, turquin, tabulated.
    #[arg(long, short, value_parser = parse_model)]
    pub model: Option<ModelKind>,
    /// Render these models side by side in one image, e.g. single,cui2023.
    #[arg(long, value_parser = parse_models)]
    pub compare: Option<ModelList>,
    /// Roughness for every metal (overrides the scene's).
    #[arg(long, short)]
    pub alpha: Option<f32>,
    /// Distribution of the built-in scenes' metals: ggx or beckmann.
    #[arg(long, default_value = "ggx", value_parser = parse_distribution)]
    pub distribution: Distribution,
    /// Bounce limit of the multiple-bounce models, 1..=256 (default: the scene file's
    /// `maxbounces`, else 10).
    #[arg(long, alias = "max-order", value_parser = parse_max_bounces)]
    pub max_bounces: Option<u32>,
    #[command(flatten)]
    pub options: ModelOptions,
    /// Samples per pixel (default: the scene's; in --time mode, a cap).
    #[arg(long, value_parser = parse_count)]
    pub spp: Option<u64>,
    /// Equal-time mode: render passes until this many seconds have passed.
    #[arg(long, allow_hyphen_values = true, value_parser = parse_seconds)]
    pub time: Option<f64>,
    /// Image size WIDTHxHEIGHT (default: the scene's).
    #[arg(long, value_parser = multibounce_cli::material::parse_resolution)]
    pub resolution: Option<(u32, u32)>,
    /// Worker threads (default: all cores). The image does not depend on it.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub threads: Option<u32>,
    /// Seed of every random stream.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Maximum path depth: scattering vertices per path, 0 for the emission the camera
    /// sees (default: the scene's).
    #[arg(long, value_parser = clap::value_parser!(u32).range(0..=1000))]
    pub max_depth: Option<u32>,
    /// Pixel filter with pbrt-v4's parameters: box (radius 0.5), gaussian (radius 1.5,
    /// sigma 0.5), triangle (radius 2), mitchell (radius 2, B = C = 1/3). Default: the
    /// scene file's PixelFilter (pbrt-v4's default: gaussian), box for built-in scenes.
    #[arg(long, value_parser = parse_filter)]
    pub filter: Option<FilterKind>,
    /// Where the paths' sample values come from: independent or sobol (shuffled,
    /// Owen-scrambled Sobol' points per pixel). Default: the scene file's Sampler (sobol
    /// for pbrt-v4's default zsobol), sobol for built-in scenes.
    #[arg(long, value_parser = parse_pixel_sampler)]
    pub pixel_sampler: Option<PixelSampler>,
    /// Output image(s): .exr (linear), .png (sRGB), .pfm; repeat for several.
    /// Default: multibounce.png and multibounce.exr (or the scene file's Film filename).
    #[arg(long, short)]
    pub out: Vec<PathBuf>,
    /// Exposure in stops for PNG output.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub exposure: f32,
    /// Write render statistics (wall time, spp, samples per second, rays per second, BRDF and traversal time shares) as JSON.
    #[arg(long)]
    pub stats: Option<PathBuf>,
    /// Save the render state here when done or interrupted (default on interrupt:
    /// the first output's name with .mbstate), to resume or extend it later.
    #[arg(long)]
    pub state: Option<PathBuf>,
    /// Continue a saved render state up to --spp passes (same settings and seed).
    #[arg(long)]
    pub resume: Option<PathBuf>,
    /// Render only the passes A..B (pass indices A to B - 1, each one sample per pixel)
    /// as a part of a larger render, for --state PART: parts of disjoint ranges rendered
    /// on any machines merge (`multibounce merge`) into the bits of one render of their
    /// passes. No image is written unless --out is given.
    #[arg(long, value_parser = parse_pass_range, conflicts_with_all = ["spp", "time"])]
    pub passes: Option<(u32, u32)>,
    /// Colour: spectral (sampled wavelengths per camera sample, spectra lifted from RGB
    /// and named spectra at full resolution, as pbrt-v4 renders: a pbrt-v4 file's colours
    /// come out as pbrt-v4's) or rgb (three channels, red, green and blue, throughout:
    /// the built-in scenes' and earlier releases' images, a little faster). Default:
    /// spectral for pbrt-v4 files, rgb for built-in scenes.
    #[arg(long, value_enum)]
    pub color: Option<ColorMode>,
    /// Do not render: list what of the --scene file is ignored or approximated, once
    /// each, with the first line it appears on and how often.
    #[arg(long)]
    pub list_unsupported: bool,
}

/// How the renderer carries colour (`--color`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ColorMode {
    Spectral,
    Rgb,
}

impl RenderArgs {
    /// Whether this render is spectral: `--color`, else spectral for scene files.
    #[must_use]
    pub fn spectral(&self) -> bool {
        self.color.map_or_else(|| is_scene_file(&self.scene), |c| c == ColorMode::Spectral)
    }
}

/// `--list-unsupported`: the scene file's warnings, grouped by what they say.
fn list_unsupported(scene: &str) -> Result<(), String> {
    if !is_scene_file(scene) {
        return Err(format!("--list-unsupported reads a pbrt-v4 file; '{scene}' is a built-in scene"));
    }
    let loaded = pbrt::load(Path::new(scene)).map_err(|e| e.to_string())?;
    // "file:line: message" -> message, keeping the first location.
    let mut groups: Vec<(String, String, usize)> = Vec::new();
    for w in &loaded.warnings {
        let (place, message) = match w.find(": ") {
            Some(i) if w[..i].rsplit(':').next().is_some_and(|l| l.parse::<usize>().is_ok()) => {
                (w[..i].to_string(), w[i + 2..].to_string())
            }
            _ => (scene.to_string(), w.clone()),
        };
        match groups.iter_mut().find(|g| g.1 == message) {
            Some(g) => g.2 += 1,
            None => groups.push((place, message, 1)),
        }
    }
    if groups.is_empty() {
        println!("{scene}: everything is rendered as pbrt-v4 describes it");
    }
    for (place, message, count) in &groups {
        let times = if *count > 1 { format!(" ({count} times)") } else { String::new() };
        println!("{message}{times}  [first at {place}]");
    }
    Ok(())
}

fn parse_seconds(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(t) if t.is_finite() && t > 0.0 && t <= 7.0 * 86_400.0 => Ok(t),
        _ => Err(format!("'{s}': expected a positive number of seconds, at most a week (604800)")),
    }
}

fn parse_filter(s: &str) -> Result<FilterKind, String> {
    FilterKind::with_defaults(s)
}

fn parse_pixel_sampler(s: &str) -> Result<PixelSampler, String> {
    s.parse()
}

/// Parses `A..B`: the passes `A` to `B - 1`, `A < B <= 1000000`.
pub fn parse_pass_range(s: &str) -> Result<(u32, u32), String> {
    let bad = || format!("malformed pass range '{s}': expected A..B with 0 <= A < B <= 1000000, e.g. 0..64");
    let (a, b) = s.trim().split_once("..").ok_or_else(bad)?;
    let (a, b): (u32, u32) = (a.trim().parse().map_err(|_| bad())?, b.trim().parse().map_err(|_| bad())?);
    if a < b && b <= 1_000_000 { Ok((a, b)) } else { Err(bad()) }
}

/// The error text `run` returns after an interrupted render was saved (exit status 130).
pub const INTERRUPTED: &str = "interrupted";

/// The settings a saved state must share to be resumed.
fn description(a: &RenderArgs, scene: &Scene, model: Option<ModelKind>) -> String {
    let o = &a.options;
    let show = |v: Option<String>| v.unwrap_or_else(|| "default".into());
    format!(
        "scene={} model={} alpha={} distribution={} max_bounces={} estimator={} mis_pdf={} sampler={} uncorrelated={} resolution={}x{} max_depth={} filter={} pixel_sampler={} seed={}{}",
        a.scene,
        model.map_or_else(|| "(scene)".to_string(), |m| m.to_string()),
        show(a.alpha.map(|x| x.to_string())),
        a.distribution.name(),
        show(a.max_bounces.map(|x| x.to_string())),
        show(o.estimator.map(|x| x.to_string())),
        show(o.mis_pdf.map(|x| x.to_string())),
        show(o.sampler.map(|x| x.to_string())),
        o.uncorrelated,
        scene.width,
        scene.height,
        scene.max_depth,
        scene.filter.kind().name(),
        scene.sampler,
        a.seed,
        // Spectral renders and pbrt-v4's masking say so; others keep the description
        // their states were saved with.
        [(scene.spectral.is_some(), " color=spectral"), (o.pbrt_masking, " pbrt_masking=true")]
            .iter()
            .filter(|(on, _)| *on)
            .map(|(_, s)| *s)
            .collect::<String>()
    )
}

/// Loads the scene and applies the command line's overrides.
/// `quiet` keeps the notes for the first of several loads (`--compare`) only.
pub fn load_scene(a: &RenderArgs, model: Option<ModelKind>, quiet: bool) -> Result<Scene, String> {
    let options = a.options.options();
    if let Some(al) = a.alpha {
        Microfacet::isotropic(Distribution::Ggx, al).map_err(|e| format!("--alpha: {e}"))?;
    }
    let mut scene = if is_scene_file(&a.scene) {
        let loaded = pbrt::load(Path::new(&a.scene)).map_err(|e| e.to_string())?;
        for w in &loaded.warnings {
            eprintln!("warning: {w}");
        }
        if model.is_none() && loaded.default_model_materials > 0 && !quiet {
            eprintln!(
                "note: {} material(s) name no \"string multibounce\" and render with multiple scattering (conductors \
                 with {}, rough dielectrics with heitz2016), which keeps its energy; pbrt-v4 renders single scattering \
                 (--model single to match it)",
                loaded.default_model_materials,
                ModelKind::default()
            );
        }
        loaded.scene
    } else {
        let choice = ModelChoice {
            model: model.unwrap_or_default(),
            options,
            max_bounces: a.max_bounces.unwrap_or(DEFAULT_MAX_BOUNCES),
            distribution: a.distribution,
        };
        builtin::scene(&a.scene, &choice, a.alpha)?
    };
    // Overrides for scene files (built-in scenes took them at construction).
    if model.is_some() || a.alpha.is_some() || a.max_bounces.is_some() || options != Options::default() {
        scene
            .override_conductors(a.alpha.is_some(), &|c: &Conductor| {
                let mut params = c.params;
                if let Some(al) = a.alpha {
                    params.microfacet = Microfacet::isotropic(params.microfacet.distribution(), al)?;
                }
                if let Some(k) = a.max_bounces {
                    params = params.with_max_bounces(k)?;
                }
                // A rough dielectric takes the model the registry says scenes render
                // glass with when this one is asked for (its own, the walk, or the one
                // it has when the model is a conductor model).
                let dielectric = matches!(c.params.fresnel, multibounce::Fresnel::Dielectric { .. });
                let kind = match model {
                    Some(m) if dielectric => m.for_glass(c.model),
                    Some(m) => m,
                    None => c.model,
                };
                // The scene file's `uncorrelated` stays unless the model does not take it;
                // a dielectric that kept its model keeps the options that model takes.
                let file = c.options.for_model(kind);
                let merged = Options { uncorrelated: options.uncorrelated || file.uncorrelated, ..options };
                let merged =
                    if kind == c.model && model.is_some_and(|m| m != kind) { merged.for_model(kind) } else { merged };
                Conductor::new(kind, params, merged)
            })
            .map_err(|e| e.to_string())?;
    }
    if let Some((w, h)) = a.resolution {
        scene.width = w;
        scene.height = h;
    }
    if let Some(d) = a.max_depth {
        scene.max_depth = d;
    }
    if let Some(f) = a.filter {
        scene.filter = Filter::new(f)?;
    }
    if let Some(s) = a.pixel_sampler {
        scene.sampler = s;
    }
    if a.spectral() {
        scene.render_spectrally(multibounce_render::spectral::Lift::srgb())?;
    }
    Ok(scene)
}

fn progress_bar(len: u64, timed: bool) -> ProgressBar {
    let bar = ProgressBar::new(len);
    let template = if timed {
        "{msg:>8} [{bar:40}] {pos} passes {elapsed}"
    } else {
        "{msg:>8} [{bar:40}] {pos}/{len} spp {elapsed}/{duration}"
    };
    if let Ok(style) = ProgressStyle::with_template(template) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_message("render");
    bar
}

/// The images to write: `--out`, else the scene file's Film filename, else
/// `multibounce.png` and `multibounce.exr`.
fn output_paths(a: &RenderArgs, filename: Option<&str>) -> Vec<PathBuf> {
    if !a.out.is_empty() {
        a.out.clone()
    } else if let Some(f) = filename {
        vec![PathBuf::from(f)]
    } else {
        vec![PathBuf::from("multibounce.png"), PathBuf::from("multibounce.exr")]
    }
}

/// Checks that every path can be written: a known image format (for images), an
/// existing folder, and a file can be created there. Runs before rendering, so that no
/// render is thrown away for a typo in `--out`.
pub(crate) fn check_writable<'a>(paths: impl Iterator<Item = &'a PathBuf>) -> Result<(), String> {
    for p in paths {
        if p.extension().is_some_and(|e| e != "mbstate") {
            image_io::Format::of(p)?;
        }
        check_files([p], &[])?;
    }
    Ok(())
}

/// Renders one scene, continuing `acc`; returns its stats.
fn render_one(
    scene: &Scene,
    a: &RenderArgs,
    stop: &AtomicBool,
    label: &str,
    acc: &mut multibounce_render::Accumulation,
) -> Result<Stats, String> {
    let spp = match (a.spp, a.time) {
        _ if a.passes.is_some() => a.passes.map_or(1, |(first, end)| end - first),
        (Some(n), _) => u32::try_from(n)
            .ok()
            .filter(|n| *n <= 1_000_000)
            .ok_or_else(|| format!("{n} samples per pixel: expected at most 1000000"))?,
        (None, Some(_)) => 1_000_000,
        (None, None) => scene.spp.max(1),
    };
    let time = match a.time {
        Some(t) if t.is_finite() && t > 0.0 && t < 7.0 * 86_400.0 => Some(Duration::from_secs_f64(t)),
        Some(t) => {
            return Err(format!("--time {t}: expected a positive number of seconds, at most a week"));
        }
        None => None,
    };
    if acc.passes > spp {
        return Err(format!("the saved state already has {} spp, more than the {spp} asked for", acc.passes));
    }
    let settings = RenderSettings { spp, time, seed: a.seed, max_depth: scene.max_depth };
    if !std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        // No bar to watch: one line per render says what runs.
        let target = time.map_or_else(|| format!("{spp} spp"), |t| format!("{:.1} s", t.as_secs_f64()));
        eprintln!("render {label}: {}x{}, {target}", scene.width, scene.height);
    }
    let bar = progress_bar(if time.is_some() { 0 } else { spp as u64 }, time.is_some());
    bar.set_message(label.to_string());
    bar.set_position(acc.passes as u64);
    let mut run = || multibounce_render::render_into(scene, &settings, acc, &|p| bar.set_position(p as u64), stop);
    let stats = match a.threads {
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n as usize)
            .build()
            .map_err(|e| format!("cannot start {n} threads: {e}"))?
            .install(run),
        None => run(),
    };
    bar.finish_and_clear();
    Ok(stats)
}

/// The models to render: `--compare`'s, else `--model`, else the single / cui2023 pair
/// for a built-in scene (what single scattering loses, at a glance) and the scene file's
/// own models for a file.
fn models_to_render(a: &RenderArgs, is_file: bool) -> Vec<Option<ModelKind>> {
    match (&a.compare, a.model) {
        (Some(list), _) => list.0.iter().map(|m| Some(*m)).collect(),
        (None, Some(m)) => vec![Some(m)],
        // Glass has no position-free model yet: its exact model is the walk.
        (None, None) if a.scene == "glass" => vec![Some(ModelKind::Single), Some(ModelKind::Heitz2016)],
        (None, None) if !is_file => vec![Some(ModelKind::Single), Some(ModelKind::Cui2023)],
        (None, None) => vec![None],
    }
}

/// What a render is labelled with: its model, or the scene file's conductor models.
fn label_of(model: Option<ModelKind>, scene: &Scene) -> String {
    if let Some(m) = model {
        return m.to_string();
    }
    let mut names: Vec<String> = scene
        .materials
        .iter()
        .filter_map(|m| match m {
            multibounce_render::Material::Conductor(c) => Some(c.model.to_string()),
            multibounce_render::Material::Coated(c) => c.base.as_ref().map(|b| format!("coated {}", b.model)),
            _ => None,
        })
        .collect();
    names.sort();
    names.dedup();
    if names.is_empty() { "no conductors".into() } else { names.join("+") }
}

pub fn run(a: RenderArgs) -> Result<(), String> {
    if a.list_unsupported {
        return list_unsupported(&a.scene);
    }
    // Outputs named on the command line are checked before the scene is even loaded.
    check_writable(a.out.iter().chain(&a.state))?;
    let stop = Arc::new(AtomicBool::new(false));
    {
        // First Ctrl-C: finish the pass and write what we have; a second one exits at once.
        let stop = stop.clone();
        if let Err(e) = ctrlc::set_handler(move || {
            if stop.swap(true, Ordering::SeqCst) {
                std::process::exit(130);
            }
        }) {
            eprintln!("warning: Ctrl-C will not save a partial image ({e})");
        }
    }
    let models = models_to_render(&a, is_scene_file(&a.scene));
    // Every scene is loaded, and every output checked, before any rendering.
    let scenes =
        models.iter().enumerate().map(|(i, m)| load_scene(&a, *m, i > 0)).collect::<Result<Vec<Scene>, String>>()?;
    // A part writes its state, and an image only where --out asks for one.
    let outs = if a.passes.is_some() && a.out.is_empty() {
        if a.state.is_none() {
            return Err(
                "--passes renders a part of a render: give --state PART to keep it (and --out for an image of \
                        its passes alone)"
                    .into(),
            );
        }
        Vec::new()
    } else {
        output_paths(&a, scenes[0].filename.as_deref())
    };
    if a.out.is_empty() {
        check_writable(outs.iter())?;
    }
    let labels: Vec<String> = models.iter().zip(&scenes).map(|(m, s)| label_of(*m, s)).collect();
    let captions = if a.compare.is_none() && a.model.is_none() && labels.len() == 2 {
        // The default pair says what it shows.
        if scenes[0].width >= 500 {
            vec![
                "single: one bounce, as pbrt-v4 and Mitsuba 3 (energy lost)".into(),
                format!("{}: every bounce (energy kept)", labels[1]),
            ]
        } else {
            vec!["single: one bounce (energy lost)".into(), format!("{}: every bounce", labels[1])]
        }
    } else {
        labels.clone()
    };
    let descriptions: Vec<String> = models.iter().zip(&scenes).map(|(m, s)| description(&a, s, *m)).collect();
    let first_pass = a.passes.map_or(0, |(first, _)| first);
    let mut accs = match &a.resume {
        Some(path) => crate::state::load(path, &descriptions)?,
        None => scenes
            .iter()
            .map(|s| multibounce_render::Accumulation::starting_at(s.width, s.height, first_pass))
            .collect(),
    };
    if let Some(acc) = accs.iter().find(|acc| acc.first_pass != first_pass) {
        return Err(format!(
            "the saved state starts at pass {}, not {first_pass}: resume a part with the --passes it was started with",
            acc.first_pass
        ));
    }
    let mut all_stats = Vec::new();
    for ((scene, label), acc) in scenes.iter().zip(&labels).zip(&mut accs) {
        if stop.load(Ordering::SeqCst) {
            break;
        }
        let stats = render_one(scene, &a, &stop, label, acc)?;
        all_stats.push((label.clone(), scene.width, scene.height, stats));
    }
    let partial = stop.load(Ordering::SeqCst);
    let images: Vec<Image> =
        accs.iter().map(|acc| Image { width: acc.width, height: acc.height, pixels: acc.image() }).collect();
    let state_path = a.state.clone().or_else(|| partial.then(|| outs[0].with_extension("mbstate")));
    let saved: Vec<crate::state::Saved> = descriptions
        .into_iter()
        .zip(captions.iter().cloned())
        .zip(accs)
        .map(|((description, caption), acc)| crate::state::Saved { description, caption, acc })
        .collect();
    if let Some(path) = &state_path {
        crate::state::save(path, &saved)?;
    }
    let spp = all_stats.first().map_or(0, |s| s.3.spp);
    let attributes = vec![
        ("multibounce/scene", a.scene.clone()),
        ("multibounce/models", labels.join(",")),
        ("multibounce/spp", spp.to_string()),
        ("multibounce/seed", a.seed.to_string()),
        ("multibounce/partial", partial.to_string()),
    ];
    for out in &outs {
        if let Err(e) = write_image(out, &images, &captions, a.exposure, &attributes) {
            // The folder was writable before the render: keep the work anyway.
            let rescue = state_path.clone().unwrap_or_else(|| PathBuf::from("multibounce-unsaved.mbstate"));
            return Err(match crate::state::save(&rescue, &saved) {
                Ok(()) => format!("{e}; the render is saved in {} (--resume it to write the image)", rescue.display()),
                Err(e2) => format!("{e}; saving the render state failed too: {e2}"),
            });
        }
    }
    crate::stats::print(&all_stats);
    let mut written = outs.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ");
    if let (Some((first, end)), Some(state)) = (a.passes, &state_path) {
        let part = format!("the part {} (passes {first}..{end})", state.display());
        written = if written.is_empty() { part } else { format!("{written} and {part}") };
    }
    if partial {
        eprintln!("interrupted: wrote the PARTIAL image ({spp} spp) to {written}");
        if let Some(p) = &state_path {
            eprintln!("resume with the same arguments plus --resume {}", p.display());
        }
    } else {
        eprintln!("wrote {written}");
    }
    if let Some(path) = &a.stats {
        crate::stats::write_json(path, &a.scene, a.seed, partial, &all_stats)?;
    }
    if partial { Err(INTERRUPTED.into()) } else { Ok(()) }
}

/// Whether `--scene` names a file rather than a built-in scene.
fn is_scene_file(scene: &str) -> bool {
    scene.ends_with(".pbrt") || Path::new(scene).is_file()
}

/// Writes the images side by side: a PNG of several panels carries their labels (plain
/// when no font can be loaded, with a warning); EXR and PFM hold the pixels only.
pub(crate) fn write_image(
    out: &Path,
    images: &[Image],
    labels: &[String],
    exposure: f32,
    attributes: &[(&str, String)],
) -> Result<(), String> {
    if images.len() > 1 && matches!(image_io::Format::of(out)?, image_io::Format::Png) {
        let panels: Vec<(&Image, String)> = images.iter().zip(labels).map(|(i, l)| (i, l.clone())).collect();
        match crate::figure::write_png(out, &panels, exposure, None) {
            Ok(()) => return Ok(()),
            Err(e) => eprintln!("warning: {e}; writing the panels without labels"),
        }
    }
    let image = if images.len() == 1 { images[0].clone() } else { image_io::side_by_side(images) };
    image_io::write(&image, out, exposure, attributes)
}
