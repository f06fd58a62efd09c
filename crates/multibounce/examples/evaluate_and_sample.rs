//! Evaluate and sample a BSDF: `cargo run --release -p multibounce --example evaluate_and_sample`.
//!
//! Builds the default model (`cui2023`) for rough gold, prints `f cos` towards a few
//! directions next to single scattering, then estimates the directional albedo by
//! sampling, as a renderer would use the trait.

use multibounce::{Distribution, Fresnel, Microfacet, ModelKind, Options, Params, Rgb, SampleValues};
use multibounce::{direction_deg, models, sampling};

fn main() -> Result<(), multibounce::ParamError> {
    let mf = Microfacet::isotropic(Distribution::Ggx, 0.8)?;
    let params = Params::new(mf, Fresnel::preset("Au")?);
    let cui = models::build(ModelKind::Cui2023, params, Options::default())?;
    let single = models::build(ModelKind::Single, params, Options::default())?;
    println!("{}: flags {}", cui.name(), cui.flags().names());

    let wi = direction_deg(60.0, 0.0);
    let mut rng = sampling::stream(1, 0);
    println!("theta_o  f cos (cui2023, mean of 10000 evals)  f cos (single)");
    for theta_o in [0.0f32, 30.0, 60.0, 85.0] {
        let wo = direction_deg(theta_o, 180.0);
        let n = 10_000;
        let mean = (0..n).map(|_| cui.eval(wi, wo, &mut rng)).fold(Rgb::ZERO, |a, f| a + f) / n as f32;
        let s = single.eval(wi, wo, &mut rng);
        println!("{theta_o:7.0}  {:.4}  {:.4}", mean * wo.z, s * wo.z);
    }

    // Directional albedo by sampling: the mean sample weight. A renderer passes its own
    // sample values (here from the stream) and keeps `pdf` for MIS only when
    // `pdf_is_density` is false.
    let n = 100_000;
    for bsdf in [&cui, &single] {
        let mut albedo = Rgb::ZERO;
        for _ in 0..n {
            let u = SampleValues::draw(&mut rng);
            if let Some(s) = bsdf.sample(wi, u, &mut rng) {
                albedo += s.weight;
            }
        }
        println!("albedo at 60 degrees, {}: {:.4}", bsdf.name(), albedo / n as f32);
    }
    Ok(())
}
