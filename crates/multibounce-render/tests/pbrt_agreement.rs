//! What makes our images agree with pbrt-v4's and Mitsuba 3's: the depth limit counts
//! scattering vertices and the last one's BSDF ray is traced; `single` with
//! `"bool uncorrelated"` is Mitsuba's G1 G1 conductor; pixel filters have their footprint
//! and keep the mean; the low-discrepancy sampler is unbiased and stratified.
//!
//! Every expected value is computed here, independently of the renderer: the analytic
//! direct lighting of a diffuse floor, a textbook GGX and conductor Fresnel, the filters'
//! formulas integrated numerically.

use multibounce_render::{Accumulation, FilterKind, PixelSampler, RenderSettings, Scene, pbrt, render};
use std::path::Path;
use std::sync::atomic::AtomicBool;

fn load(text: &str) -> Scene {
    pbrt::parse(text, "t.pbrt", Path::new("tests/data")).unwrap().scene
}

fn run(scene: &Scene, spp: u32, max_depth: u32, seed: u64) -> Accumulation {
    let settings = RenderSettings { spp, time: None, seed, max_depth };
    render(scene, &settings, &|_| {}, &AtomicBool::new(false)).0
}

/// Mean luminance and its standard error over `pixels` (pixels independent; each pixel's
/// variance from its passes).
fn mean_over(acc: &Accumulation, pixels: &[usize]) -> (f64, f64) {
    let img = acc.image();
    let var = acc.variance();
    let n = pixels.len() as f64;
    let m = pixels.iter().map(|&i| f64::from(multibounce_render::luminance(img[i]))).sum::<f64>() / n;
    let v = pixels.iter().map(|&i| var[i]).sum::<f64>() / (n * n);
    (m, v.sqrt())
}

/// A large diffuse floor (albedo 0.5) under a constant white sky, seen from above, with an
/// optional rough gold sphere standing on it.
fn floor_scene(sphere: bool) -> Scene {
    let sphere = if sphere {
        r#"AttributeBegin
  Material "conductor" "spectrum eta" "metal-Au-eta" "spectrum k" "metal-Au-k"
      "float roughness" 0.5 "bool remaproughness" false "string multibounce" "single"
  Translate 0 0 1
  Shape "sphere" "float radius" 1
AttributeEnd"#
    } else {
        ""
    };
    load(&format!(
        r#"LookAt 0 -6 6  0 0 0.5  0 0 1
Camera "perspective" "float fov" 40
Film "rgb" "integer xresolution" 24 "integer yresolution" 24
Sampler "independent" "integer pixelsamples" 16
PixelFilter "box"
WorldBegin
LightSource "infinite" "rgb L" [1 1 1]
Material "diffuse" "rgb reflectance" [0.5 0.5 0.5]
Shape "trianglemesh" "point3 P" [-1000 -1000 0 1000 -1000 0 1000 1000 0 -1000 1000 0] "integer indices" [0 1 2 0 2 3]
{sphere}
"#
    ))
}

/// What each pixel's camera ray hits first: 0 floor, 1 sphere (by the pixel's four
/// corners and centre, so that edge pixels are left out).
fn pixels_seeing(scene: &Scene, what: u32) -> Vec<usize> {
    let (w, h) = (scene.width, scene.height);
    let hit = |x: f32, y: f32| scene.intersect(&scene.camera.ray(w, h, x, y)).map(|h| h.prim);
    (0..(w * h) as usize)
        .filter(|&i| {
            let (x, y) = ((i as u32 % w) as f32, (i as u32 / w) as f32);
            [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0), (0.5, 0.5)].iter().all(|(dx, dy)| {
                let p = hit(x + dx, y + dy);
                match what {
                    0 => p.is_some_and(|p| p < 2),
                    _ => p.is_some_and(|p| p >= 2),
                }
            })
        })
        .collect()
}

/// Depth 1 is direct lighting: the diffuse floor under a constant sky of radiance 1
/// reflects exactly its albedo (0.5); depth 0 shows only emission (the floor is black);
/// deeper paths change nothing on a floor with nothing above it.
#[test]
fn a_diffuse_floor_under_a_constant_sky_reflects_its_albedo_at_every_depth() {
    let scene = floor_scene(false);
    let floor = pixels_seeing(&scene, 0);
    assert!(floor.len() > 300);
    let (m0, _) = mean_over(&run(&scene, 8, 0, 1), &floor);
    assert_eq!(m0, 0.0, "depth 0: the floor emits nothing");
    for depth in [1, 2, 3, 40] {
        let (m, se) = mean_over(&run(&scene, 16, depth, 2), &floor);
        assert!((m - 0.5).abs() < 5.0 * se + 1e-4, "depth {depth}: floor {m} +- {se}, expected 0.5");
    }
}

/// With a sphere on the floor, depth limits matter exactly where light bounces between
/// them: the sphere's mean grows with the limit (its lower half sees the lit floor only
/// from depth 2), while floor pixels far from the sphere, whose hemisphere it barely
/// covers, agree with the deep render at depth 2 already.
#[test]
fn depth_limits_differ_only_where_light_bounces_between_objects() {
    let scene = floor_scene(true);
    let sphere = pixels_seeing(&scene, 1);
    assert!(sphere.len() > 30);
    let deep = run(&scene, 64, 40, 9);
    let (md, sd) = mean_over(&deep, &sphere);
    let mut last = 0.0;
    for depth in [1, 2, 3] {
        let (m, se) = mean_over(&run(&scene, 64, depth, 9 + u64::from(depth)), &sphere);
        assert!(m > last - 5.0 * se, "depth {depth}: sphere {m} below depth {} ({last})", depth - 1);
        if depth == 1 {
            assert!(md - m > 5.0 * (se * se + sd * sd).sqrt(), "depth 1 must miss the floor's light: {m} vs {md}");
        }
        last = m;
    }
    // Far floor pixels: the top rows of the image (far behind the sphere, seen past it).
    let w = scene.width as usize;
    let far: Vec<usize> = pixels_seeing(&scene, 0).into_iter().filter(|i| i / w < 3).collect();
    assert!(far.len() >= 40);
    let (m2, s2) = mean_over(&run(&scene, 64, 2, 20), &far);
    let (m40, s40) = mean_over(&deep, &far);
    assert!((m2 - m40).abs() < 5.0 * (s2 * s2 + s40 * s40).sqrt() + 1e-4, "far floor: depth 2 {m2}, deep {m40}");
}

/// Textbook GGX (isotropic): `D(h)` and Smith's `Lambda`.
fn ggx_d(cos_h: f64, a: f64) -> f64 {
    let c2 = cos_h * cos_h;
    let t = c2 * (a * a - 1.0) + 1.0;
    a * a / (std::f64::consts::PI * t * t)
}

fn ggx_lambda(cos: f64, a: f64) -> f64 {
    let t2 = (1.0 - cos * cos) / (cos * cos);
    0.5 * ((1.0 + a * a * t2).sqrt() - 1.0)
}

/// Unpolarised conductor Fresnel reflectance (the textbook closed form).
fn conductor(cos: f64, eta: f64, k: f64) -> f64 {
    let c2 = cos * cos;
    let s2 = 1.0 - c2;
    let t0 = eta * eta - k * k - s2;
    let a2b2 = (t0 * t0 + 4.0 * eta * eta * k * k).sqrt();
    let a = (0.5 * (a2b2 + t0)).sqrt();
    let rs = (a2b2 + c2 - 2.0 * a * cos) / (a2b2 + c2 + 2.0 * a * cos);
    let t1 = c2 * a2b2 + s2 * s2;
    let rp = rs * (t1 - 2.0 * a * cos * s2) / (t1 + 2.0 * a * cos * s2);
    0.5 * (rs + rp)
}

/// A rough conductor plane lit by a distant light and seen through a narrow camera: the
/// pixel is `f(wi, wo) L cos(theta_l)`. With `"bool uncorrelated" true`, `single` is
/// `F D G1(wi) G1(wo) / (4 cos_i cos_o)` (Mitsuba's `roughconductor`); without it, the
/// height-correlated `G2` (pbrt-v4's), which differs here by several percent.
#[test]
fn uncorrelated_single_is_the_g1_g1_conductor_in_a_direct_lighting_render() {
    let (alpha, eta, k) = (0.8f64, 1.5f64, 3.0f64);
    // Camera at 70 degrees from the normal, light at 60 degrees on the other side.
    let (tv, tl) = (70f64.to_radians(), 60f64.to_radians());
    let cam = [0.0, -10.0 * tv.sin(), 10.0 * tv.cos()];
    let light = [0.0, tl.sin(), tl.cos()];
    let scene = |uncorrelated: &str| {
        load(&format!(
            r#"LookAt {} {} {}  0 0 0  0 0 1
Camera "perspective" "float fov" 0.5
Film "rgb" "integer xresolution" 4 "integer yresolution" 4
PixelFilter "box"
WorldBegin
LightSource "distant" "point3 from" [{} {} {}] "point3 to" [0 0 0] "rgb L" [1 1 1]
Material "conductor" "rgb eta" [{eta} {eta} {eta}] "rgb k" [{k} {k} {k}] "float roughness" {alpha}
    "bool remaproughness" false "string multibounce" "single" {uncorrelated}
Shape "trianglemesh" "point3 P" [-100 -100 0 100 -100 0 100 100 0 -100 100 0] "integer indices" [0 1 2 0 2 3]
"#,
            cam[0], cam[1], cam[2], light[0], light[1], light[2]
        ))
    };
    let wo = [cam[0] / 10.0, cam[1] / 10.0, cam[2] / 10.0]; // towards the camera
    let (ci, co) = (light[2], wo[2]);
    let h = [light[0] + wo[0], light[1] + wo[1], light[2] + wo[2]];
    let hl = (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt();
    let cos_h = h[2] / hl;
    let cos_d = (light[0] * h[0] + light[1] * h[1] + light[2] * h[2]) / hl;
    let common = conductor(cos_d, eta, k) * ggx_d(cos_h, alpha) / (4.0 * ci * co) * ci;
    let (li, lo) = (ggx_lambda(ci, alpha), ggx_lambda(co, alpha));
    let g1g1 = common / ((1.0 + li) * (1.0 + lo));
    let g2 = common / (1.0 + li + lo);
    assert!((g2 - g1g1) / g1g1 > 0.05, "the test must tell the two apart");
    for (param, expect) in [("\"bool uncorrelated\" true", g1g1), ("", g2)] {
        let s = scene(param);
        let img = run(&s, 64, 1, 4).image();
        let mean = img.iter().map(|c| f64::from(c.x)).sum::<f64>() / img.len() as f64;
        // Within the pixels' quarter-degree footprint f changes by well under 0.5 %.
        assert!((mean - expect).abs() < 5e-3 * expect, "{param:?}: {mean} against {expect}");
    }
}

/// A sharp vertical edge (sky radiance 1 on the left, a black wall on the right, the
/// edge on a pixel boundary) seen at depth 0: pixel `i` is the share of the filter,
/// centred on it, that falls left of the edge, i.e. its normalised integral up to the
/// edge. Filters' formulas are integrated here by the midpoint rule.
#[test]
fn an_edge_has_each_filters_footprint() {
    type Profile = Box<dyn Fn(f64) -> f64>;
    let filters: [(&str, Profile, f64); 3] = [
        ("box", Box::new(|x: f64| if x.abs() <= 0.5 { 1.0 } else { 0.0 }), 0.5),
        (
            "gaussian",
            Box::new(|x: f64| {
                let g = |x: f64| (-x * x / (2.0 * 0.25)).exp();
                if x.abs() <= 1.5 { (g(x) - g(1.5)).max(0.0) } else { 0.0 }
            }),
            1.5,
        ),
        ("triangle", Box::new(|x: f64| (2.0 - x.abs()).max(0.0)), 2.0),
    ];
    for (name, f, r) in &filters {
        let scene = load(&format!(
            r#"LookAt 0 0 0  0 0 1  0 1 0
Camera "perspective" "float fov" 10
Film "rgb" "integer xresolution" 16 "integer yresolution" 2
Sampler "independent"
PixelFilter "{name}"
WorldBegin
LightSource "infinite" "rgb L" [1 1 1]
Material "diffuse" "rgb reflectance" [0 0 0]
Shape "trianglemesh" "point3 P" [0 -100 10  100 -100 10  100 100 10  0 100 10] "integer indices" [0 1 2 0 2 3]
"#
        ));
        assert_eq!(scene.filter.kind(), FilterKind::with_defaults(name).unwrap());
        let n = 8192;
        let acc = run(&scene, n, 0, 5);
        let img = acc.image();
        let m = 20_000;
        let total: f64 = (0..m).map(|k| f(-r + 2.0 * r * (k as f64 + 0.5) / m as f64)).sum();
        for i in 0..16usize {
            // The edge is at film x = 8; the pixel centre at i + 0.5.
            let d = 8.0 - (i as f64 + 0.5);
            let left: f64 =
                (0..m).map(|k| -r + 2.0 * r * (k as f64 + 0.5) / m as f64).filter(|x| *x < d).map(f).sum::<f64>()
                    / total;
            let got = 0.5 * f64::from(img[i].x + img[16 + i].x);
            // Binomial noise of 2 n samples, and the midpoint rule's 1e-4.
            let se = (left * (1.0 - left) / (2.0 * f64::from(n))).sqrt();
            assert!((got - left).abs() < 5.0 * se + 2e-3, "{name} pixel {i}: {got} against {left}");
        }
    }
}

/// A constant image keeps its value under every filter (Mitchell's negative lobes
/// included) and with either sampler.
#[test]
fn a_constant_image_keeps_its_mean_under_every_filter_and_sampler() {
    for filter in ["box", "gaussian", "triangle", "mitchell"] {
        for sampler in ["independent", "sobol"] {
            let scene = load(&format!(
                r#"Camera "perspective" "float fov" 60
Film "rgb" "integer xresolution" 8 "integer yresolution" 8
Sampler "{sampler}"
PixelFilter "{filter}"
WorldBegin
LightSource "infinite" "rgb L" [0.7 0.7 0.7]
"#
            ));
            let acc = run(&scene, 256, 1, 8);
            let all: Vec<usize> = (0..64).collect();
            let (m, se) = mean_over(&acc, &all);
            assert!((m - 0.7).abs() < 5.0 * se + 1e-3, "{filter}/{sampler}: {m} +- {se}");
        }
    }
}

/// The Sobol' sampler renders the same image in expectation as independent samples (the
/// floor and sphere scene at depth 3), with less noise per pixel at equal passes.
#[test]
fn the_sobol_sampler_is_unbiased_and_less_noisy_at_equal_spp() {
    let mut scene = floor_scene(true);
    let sphere = pixels_seeing(&scene, 1);
    let mut means = Vec::new();
    for sampler in [PixelSampler::Independent, PixelSampler::Sobol] {
        scene.sampler = sampler;
        // The spread of 16 seeds' pixel means measures each sampler's error honestly
        // (the passes of a Sobol' pixel are not independent).
        let renders: Vec<Vec<f32>> = (0..16)
            .map(|seed| {
                run(&scene, 64, 3, 100 + seed).image().iter().map(|c| multibounce_render::luminance(*c)).collect()
            })
            .collect();
        let pixel_mse: f64 = sphere
            .iter()
            .map(|&i| {
                let v: Vec<f64> = renders.iter().map(|r| f64::from(r[i])).collect();
                let m = v.iter().sum::<f64>() / 16.0;
                v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / 15.0
            })
            .sum::<f64>()
            / sphere.len() as f64;
        let mean: Vec<f64> = renders
            .iter()
            .map(|r| sphere.iter().map(|&i| f64::from(r[i])).sum::<f64>() / sphere.len() as f64)
            .collect();
        let m = mean.iter().sum::<f64>() / 16.0;
        let se = (mean.iter().map(|x| (x - m).powi(2)).sum::<f64>() / 15.0 / 16.0).sqrt();
        means.push((m, se, pixel_mse));
    }
    let ((mi, si, vi), (ms, ss, vs)) = (means[0], means[1]);
    assert!((mi - ms).abs() < 5.0 * (si * si + ss * ss).sqrt() + 1e-4, "independent {mi} +- {si}, sobol {ms} +- {ss}");
    assert!(vs < vi, "sobol per-pixel variance {vs} against independent {vi}");
}

/// What pbrt-v4 files name and we render differently is said, with its line: an unclosed
/// `AttributeBegin`, a sampler we replace, a filter we lack; pbrt-v4's defaults (gaussian
/// filter, a low-discrepancy sampler) apply when the file names none.
#[test]
fn scene_files_get_pbrt_defaults_and_warnings_for_what_differs() {
    let loaded = pbrt::parse(
        "Sampler \"halton\"\nPixelFilter \"sinc\"\nWorldBegin\nLightSource \"infinite\"\nAttributeBegin\n",
        "t.pbrt",
        Path::new("tests/data"),
    )
    .unwrap();
    let all = loaded.warnings.join("\n");
    for needle in
        ["t.pbrt:1: sampler \"halton\"", "t.pbrt:2: pixel filter \"sinc\"", "AttributeBegin without AttributeEnd"]
    {
        assert!(all.contains(needle), "missing '{needle}' in:\n{all}");
    }
    let plain = pbrt::parse("WorldBegin\nLightSource \"infinite\"\n", "t.pbrt", Path::new("tests/data")).unwrap();
    assert_eq!(plain.scene.filter.kind(), FilterKind::with_defaults("gaussian").unwrap());
    assert_eq!(plain.scene.sampler, PixelSampler::Sobol);
    assert!(plain.warnings.iter().all(|w| !w.contains("AttributeBegin")));
    let custom = pbrt::parse(
        "PixelFilter \"gaussian\" \"float sigma\" 0.7 \"float xradius\" 2\nWorldBegin\n",
        "t.pbrt",
        Path::new("tests/data"),
    )
    .unwrap();
    assert_eq!(
        custom.scene.filter.kind(),
        FilterKind::Gaussian { radius: glam::Vec2::new(2.0, 1.5), sigma: 0.7 },
        "pbrt-v4's parameter names"
    );
    let bad = pbrt::parse("PixelFilter \"box\" \"float xradius\" -1\nWorldBegin\n", "t.pbrt", Path::new("tests/data"));
    assert!(bad.err().unwrap().to_string().starts_with("t.pbrt:1: "));
}
