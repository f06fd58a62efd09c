//! The model registry is the one place that says what a model supports: the library's
//! constructors and the pbrt-v4 loader accept exactly its (model, Fresnel kind) pairs and
//! refuse the rest with the registry's one message; scenes render glass with the model the
//! registry names. (The command line, the C API and the Python package have the same test
//! in their own suites.)

use multibounce::models::{Glass, Model, ModelKind, Options};
use multibounce::{Bsdf, Distribution, Fresnel, Microfacet, ParamError, Params};
use multibounce_render::pbrt;
use std::path::Path;

/// The registry's refusal of a dielectric Fresnel for `kind`.
fn refusal(kind: ModelKind) -> String {
    ParamError::NoDielectric { model: kind.name() }.to_string()
}

#[test]
fn the_library_accepts_exactly_the_registrys_pairs() {
    let mf = Microfacet::isotropic(Distribution::Ggx, 0.4).unwrap();
    let mut with_dielectric = Vec::new();
    for kind in ModelKind::ALL {
        let info = kind.info();
        assert_eq!(info.kind, kind);
        assert_eq!(info.name, kind.name());
        assert!(Model::new(kind, Params::new(mf, Fresnel::preset("Au").unwrap()), Options::default()).is_ok());
        let glass = Model::new(kind, Params::new(mf, Fresnel::dielectric(1.5).unwrap()), Options::default());
        match glass {
            Ok(m) => {
                assert!(info.dielectric(), "{kind}: built with a dielectric Fresnel");
                assert!(m.flags().contains(multibounce::BsdfFlags::TRANSMISSION), "{kind}");
                with_dielectric.push(kind.name());
            }
            Err(e) => {
                assert!(!info.dielectric(), "{kind}: refused a dielectric Fresnel: {e}");
                assert_eq!(e.to_string(), refusal(kind));
            }
        }
        // What a scene renders its glass with when this model is asked for always takes
        // a dielectric Fresnel.
        let glass_model = kind.for_glass(ModelKind::Heitz2016);
        assert!(glass_model.info().dielectric(), "{kind} -> {glass_model}");
        assert_eq!(glass_model == kind, info.glass == Glass::Own, "{kind}");
    }
    // The message lists exactly the models the registry gives a dielectric version.
    let message = refusal(ModelKind::Wang2022);
    let (last, rest) = with_dielectric.split_last().unwrap();
    assert!(message.ends_with(&format!("{} and {last})", rest.join(", "))), "{message}");
    assert!(with_dielectric.len() >= 2);
}

#[test]
fn the_pbrt_loader_accepts_exactly_the_registrys_pairs() {
    let scene = |material: &str| {
        format!(
            "LookAt 0 -4 0  0 0 0  0 0 1\nCamera \"perspective\"\nFilm \"rgb\" \"integer xresolution\" 8 \"integer yresolution\" 8\nWorldBegin\nMaterial {material}\nShape \"sphere\" \"float radius\" 1\n"
        )
    };
    for kind in ModelKind::ALL {
        let name = kind.name();
        let conductor = scene(&format!("\"conductor\" \"float roughness\" 0.3 \"string multibounce\" \"{name}\""));
        assert!(pbrt::parse(&conductor, "t.pbrt", Path::new(".")).is_ok(), "{name} conductor");
        let glass = scene(&format!(
            "\"dielectric\" \"float roughness\" 0.3 \"float eta\" 1.5 \"string multibounce\" \"{name}\""
        ));
        match pbrt::parse(&glass, "t.pbrt", Path::new(".")) {
            Ok(_) => assert!(kind.info().dielectric(), "{name}: a rough dielectric loaded"),
            Err(e) => {
                assert!(!kind.info().dielectric(), "{name}: {e}");
                assert!(e.to_string().contains(&refusal(kind)), "{name}: {e}");
            }
        }
    }
}

/// The README's model table lists exactly the registry's models, in its order.
#[test]
fn the_readme_lists_the_registrys_models() {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../README.md")).unwrap();
    let table = readme.split("## Models").nth(1).unwrap();
    let names: Vec<&str> = table
        .lines()
        .skip_while(|l| !l.starts_with("| name"))
        .skip(2)
        .take_while(|l| l.starts_with('|'))
        .filter_map(|l| l.split('`').nth(1))
        .collect();
    let registry: Vec<&str> = ModelKind::ALL.iter().map(|k| k.name()).collect();
    assert_eq!(names, registry);
}
