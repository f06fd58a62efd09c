//! The parts of the `multibounce` command line that other code (tests, fuzz targets) calls:
//! the material arguments, every value parser and the output-path checks.

pub mod engines;
pub mod material;
pub mod output;
pub mod table_files;

/// Fuzz body for the command line's value parsers: each line of `data` goes through every
/// parser. They must return `Ok` or `Err`, never panic.
pub fn fuzz_values(data: &[u8]) {
    use material::*;
    let text = String::from_utf8_lossy(data);
    for s in text.lines().chain(std::iter::once(text.as_ref())) {
        let _ = parse_models(s);
        let _ = parse_model(s);
        let _ = parse_sampler(s);
        let _ = parse_alpha(s);
        let _ = parse_distribution(s);
        let _ = parse_fresnel(s);
        let _ = parse_max_bounces(s);
        let _ = parse_mis_pdf(s);
        let _ = parse_estimator(s);
        let _ = parse_theta(s);
        let _ = parse_phi(s);
        let _ = parse_direction(s).map(|d| d.vector());
        let _ = parse_count(s);
        let _ = parse_resolution(s);
    }
}
