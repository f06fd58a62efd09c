//! The renderer: furnace, determinism across thread counts, BVH against brute force,
//! scene files, image files.

use glam::Vec3;
use multibounce::sampling::{stream, uniform};
use multibounce_render::builtin::{self, ModelChoice};
use multibounce_render::geometry::{Ray, intersect_all};
use multibounce_render::image_io::{self, Image};
use multibounce_render::{PixelSampler, RenderSettings, Scene, pbrt, render};
use std::path::Path;
use std::sync::atomic::AtomicBool;

fn furnace(
    model: multibounce::ModelKind,
    alpha: f32,
    size: u32,
    spp: u32,
) -> (Scene, multibounce_render::Accumulation) {
    let choice = ModelChoice { model, ..ModelChoice::default() };
    let mut scene = builtin::scene("furnace", &choice, Some(alpha)).unwrap();
    scene.width = size;
    scene.height = size;
    // The tests' standard errors come from per-pixel variances, which assume independent
    // passes.
    scene.sampler = PixelSampler::Independent;
    let settings = RenderSettings { spp, time: None, seed: 3, max_depth: 16 };
    let (acc, _) = render(&scene, &settings, &|_| {}, &AtomicBool::new(false));
    (scene, acc)
}

/// Pixels whose four corners all see the sphere.
fn interior(scene: &Scene) -> Vec<usize> {
    let (w, h) = (scene.width, scene.height);
    let hits = |x: f32, y: f32| scene.intersect(&scene.camera.ray(w, h, x, y)).is_some();
    (0..(w * h) as usize)
        .filter(|&i| {
            let (x, y) = ((i as u32 % w) as f32, (i as u32 / w) as f32);
            hits(x, y) && hits(x + 1.0, y) && hits(x, y + 1.0) && hits(x + 1.0, y + 1.0)
        })
        .collect()
}

/// A sphere scene file in a white furnace of 1, rendered at 64 spp: the mean luminance of
/// the pixels wholly on the sphere, and its standard error from the per-pixel variances.
fn furnace_interior(text: &str, seed: u64) -> (f64, f64) {
    let loaded = pbrt::parse(text, "t.pbrt", Path::new(".")).unwrap();
    assert!(
        loaded.warnings.iter().all(|w| !w.contains("smooth") && !w.contains("not supported")),
        "{:?}",
        loaded.warnings
    );
    let mut scene = loaded.scene;
    // pbrt-v4's default sampler is Sobol'; the standard error below comes from per-pixel
    // variances, which assume independent passes.
    scene.sampler = PixelSampler::Independent;
    let pixels = interior(&scene);
    assert!(pixels.len() > 100);
    let settings = RenderSettings { spp: 64, time: None, seed, max_depth: 100 };
    let (acc, _) = render(&scene, &settings, &|_| {}, &AtomicBool::new(false));
    let (img, var) = (acc.image(), acc.variance());
    let n = pixels.len() as f64;
    let mean = pixels.iter().map(|&i| f64::from(multibounce_render::luminance(img[i]))).sum::<f64>() / n;
    (mean, (pixels.iter().map(|&i| var[i]).sum::<f64>() / (n * n)).sqrt())
}

/// The furnace scene around `material` (a pbrt-v4 Material directive's arguments).
fn furnace_text(material: &str) -> String {
    format!(
        "LookAt 0 -4 0  0 0 0  0 0 1\nCamera \"perspective\" \"float fov\" 30\nFilm \"rgb\" \"integer xresolution\" 24 \"integer yresolution\" 24\nPixelFilter \"box\"\nWorldBegin\nLightSource \"infinite\" \"rgb L\" [1 1 1]\nMaterial {material}\nShape \"sphere\" \"float radius\" 1\n"
    )
}

#[test]
fn furnace_sphere_vanishes_for_cui2023_and_is_darker_for_single() {
    for alpha in [0.3f32, 1.0] {
        let (scene, acc) = furnace(multibounce::ModelKind::Cui2023, alpha, 64, 64);
        let img = acc.image();
        let var = acc.variance();
        let px = interior(&scene);
        assert!(px.len() > 1000, "{} interior pixels", px.len());
        let mean: f64 = px.iter().map(|&i| img[i].x as f64).sum::<f64>() / px.len() as f64;
        assert!((mean - 1.0).abs() < 0.01, "alpha {alpha}: mean sphere pixel {mean}");
        // Every 8 x 8 block of interior pixels within its noise.
        let w = scene.width as usize;
        for by in 0..scene.height as usize / 8 {
            for bx in 0..w / 8 {
                let block: Vec<usize> = px.iter().copied().filter(|&i| i % w / 8 == bx && i / w / 8 == by).collect();
                if block.len() < 64 {
                    continue;
                }
                let m: f64 = block.iter().map(|&i| img[i].x as f64).sum::<f64>() / 64.0;
                let se = (block.iter().map(|&i| var[i]).sum::<f64>()).sqrt() / 64.0;
                assert!((m - 1.0).abs() <= 5.0 * se + 2e-3, "alpha {alpha} block ({bx},{by}): {m} +- {se}");
            }
        }
    }
    let (scene, acc) = furnace(multibounce::ModelKind::Single, 1.0, 64, 16);
    let img = acc.image();
    let px = interior(&scene);
    let mean: f64 = px.iter().map(|&i| img[i].x as f64).sum::<f64>() / px.len() as f64;
    assert!(mean < 0.97, "single at alpha 1 should look darker: {mean}");
}

#[test]
fn diffuse_sphere_in_a_white_furnace_has_its_albedo() {
    // Next-event estimation of the environment (cosine about the shading normal) and BRDF
    // sampling, combined by MIS: a convex Lambertian sphere of albedo 0.5 under a uniform
    // white sky reflects exactly 0.5 wherever its environment pdfs are consistent.
    let choice = ModelChoice::default();
    let mut scene = builtin::scene("furnace", &choice, None).unwrap();
    (scene.width, scene.height) = (48, 48);
    scene.sampler = PixelSampler::Independent; // per-pixel variances of independent passes
    for m in &mut scene.materials {
        *m = multibounce_render::Material::diffuse(multibounce::Rgb::splat(0.5));
    }
    // Depth 1 too: the sphere is lit directly, by next-event estimation and by the
    // BSDF-sampled ray of its only vertex, which must still be traced to the sky.
    for max_depth in [4, 1] {
        scene.max_depth = max_depth;
        let settings = RenderSettings { spp: 64, time: None, seed: 5, max_depth };
        let (acc, _) = render(&scene, &settings, &|_| {}, &AtomicBool::new(false));
        let (img, var) = (acc.image(), acc.variance());
        let px = interior(&scene);
        let mean = px.iter().map(|&i| img[i].y as f64).sum::<f64>() / px.len() as f64;
        let se = px.iter().map(|&i| var[i]).sum::<f64>().sqrt() / px.len() as f64;
        assert!((mean - 0.5).abs() <= 5.0 * se + 1e-4, "max depth {max_depth}: mean {mean} +- {se}");
    }
}

#[test]
fn images_are_identical_on_one_and_two_threads() {
    let choice = ModelChoice::default();
    let mut scene = builtin::scene("spheres", &choice, None).unwrap();
    scene.width = 64;
    scene.height = 32;
    let settings = RenderSettings { spp: 4, time: None, seed: 11, max_depth: 8 };
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| render(&scene, &settings, &|_| {}, &AtomicBool::new(false)).0)
    };
    let (a, b) = (run(1), run(2));
    assert!(a == b, "images differ between 1 and 2 threads");
    assert!(a.image().iter().any(|p| p.max_element() > 0.0));
}

#[test]
fn bvh_agrees_with_brute_force() {
    let scene = builtin::scene("paper", &ModelChoice::default(), None).unwrap();
    let mut rng = stream(5, 0);
    let mut hits = 0;
    for _ in 0..3000 {
        let o = Vec3::new(uniform(&mut rng) * 6.0 - 3.0, -5.0 + uniform(&mut rng), uniform(&mut rng) * 3.0);
        let target = Vec3::new(uniform(&mut rng) * 3.0 - 1.5, uniform(&mut rng) - 0.5, uniform(&mut rng) * 2.5);
        let ray = Ray { o, d: (target - o).normalize() };
        let a = scene.intersect(&ray);
        let b = intersect_all(&scene.primitives, &ray, f32::INFINITY);
        match (a, b) {
            (Some(x), Some(y)) => {
                assert!((x.t - y.t).abs() <= 1e-5 * y.t, "{} vs {}", x.t, y.t);
                hits += 1;
            }
            (None, None) => {}
            (x, y) => panic!("bvh {x:?} vs brute force {y:?}"),
        }
        assert_eq!(scene.occluded(&ray, 1e30), b.is_some());
    }
    assert!(hits > 1000);
}

#[test]
fn the_example_scene_file_parses_with_warnings_for_what_it_skips() {
    let loaded = pbrt::load(Path::new("tests/data/all.pbrt")).unwrap();
    let s = &loaded.scene;
    assert_eq!((s.width, s.height, s.spp, s.max_depth), (96, 64, 4, 6));
    assert_eq!(s.filename.as_deref(), Some("all.exr"));
    // floor (2) + 3 spheres + ply quad (2) + the disk's triangles (128 segments)
    assert!((7 + 128..7 + 260).contains(&s.primitives.len()), "{} primitives", s.primitives.len());
    // point, distant, 2 area triangles, infinite
    assert_eq!(s.lights.len(), 5);
    let w = loaded.warnings.join("\n");
    for skipped in ["disk", "\"integer seed\"", "sampler \"halton\""] {
        assert!(w.contains(skipped), "no warning for {skipped}: {w}");
    }
    assert!(loaded.warnings.iter().all(|w| w.contains("all.pbrt:")), "warnings carry file:line: {w}");
    assert!(s.materials.iter().any(|m| matches!(m, multibounce_render::Material::Coated(_))), "coateddiffuse");
}

#[test]
fn malformed_scene_files_fail_with_their_line() {
    let cases = [
        ("WorldBegin\nShape \"sphere\" \"float radius\" [ 1\nAttributeEnd\n", 2),
        ("LookAt 0 0 0\nWorldBegin\n", 1),
        ("WorldBegin\nAttributeEnd\n", 2),
        ("WorldBegin\n\nShape \"trianglemesh\" \"point3 P\" [ 0 0 0 1 0 0 0 1 0 ] \"integer indices\" [ 0 1 7 ]\n", 3),
        ("WorldBegin\nMaterial \"conductor\" \"float roughness\" -4 \"string multibounce\" \"nosuch\"\n", 2),
        ("WorldBegin\nNamedMaterial \"missing\"\n", 2),
        ("Film \"rgb\" \"integer xresolution\" [ 0 ]\nWorldBegin\n", 1),
        ("WorldBegin\nShape \"sphere\" \"float radius\" \"one\"\n", 2),
        ("WorldBegin\n\"stray\"\n", 2),
        ("WorldBegin\nShape \"plymesh\" \"string filename\" \"nope.ply\"\n", 2),
        ("Shape \"sphere\"\n", 1),
    ];
    for (text, line) in cases {
        let e =
            pbrt::parse(text, "t.pbrt", Path::new("tests/data")).err().unwrap_or_else(|| panic!("accepted: {text}"));
        assert_eq!(e.line, line, "{text}: {e}");
        assert!(e.to_string().starts_with(&format!("t.pbrt:{line}: ")), "{e}");
    }
}

#[test]
fn messages_cut_unbounded_tokens() {
    let long = "x".repeat(100_000);
    let warn = format!("WorldBegin\nMaterial \"{long}\"\nShape \"sphere\"\n");
    let loaded = pbrt::parse(&warn, "t.pbrt", Path::new("tests/data")).unwrap();
    assert!(!loaded.warnings.is_empty());
    assert!(loaded.warnings.iter().all(|w| w.len() < 400), "{:?}", loaded.warnings);
    assert!(loaded.warnings.iter().any(|w| w.contains("100057 characters")), "{:?}", loaded.warnings);
    let fail = format!("WorldBegin\nShape \"sphere\" \"float radius\" [ 1{long} ]\n");
    let e = pbrt::parse(&fail, "t.pbrt", Path::new("tests/data")).err().unwrap();
    assert!(e.to_string().len() < 400, "{} characters", e.to_string().len());
}

#[test]
fn image_files_round_trip() {
    let dir = std::env::temp_dir().join(format!("mb-io-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let img = Image {
        width: 5,
        height: 3,
        pixels: (0..15).map(|i| multibounce::Rgb::new(i as f32, 0.5 * i as f32, 1.0 / (1.0 + i as f32))).collect(),
    };
    for ext in ["exr", "pfm"] {
        let p = dir.join(format!("a.{ext}"));
        image_io::write(&img, &p, 0.0, &[("multibounce/partial", "false".into())]).unwrap();
        assert_eq!(image_io::read(&p).unwrap(), img, "{ext}");
    }
    image_io::write(&img, &dir.join("a.png"), 0.0, &[]).unwrap();
    assert!(image_io::write(&img, &dir.join("a.bmp"), 0.0, &[]).is_err());
    // No temporary files are left behind.
    let names: Vec<String> =
        std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert!(names.iter().all(|n| !n.starts_with(".tmp")), "{names:?}");
    std::fs::remove_dir_all(&dir).ok();
}

/// A rough glass sphere (heitz2016's walk through both media, eta 1.5) in a white
/// furnace vanishes: nothing is absorbed and every path leaves; single scattering
/// darkens it. Also from a scene file, where a rough dielectric renders rough.
#[test]
fn a_rough_glass_sphere_vanishes_in_a_white_furnace_with_the_walk() {
    for (model, vanishes) in [("heitz2016", true), ("single", false)] {
        let (mean, se) = furnace_interior(
            &furnace_text(&format!(
                "\"dielectric\" \"float eta\" 1.5 \"float roughness\" 0.5 \"bool remaproughness\" false \"string multibounce\" \"{model}\""
            )),
            5,
        );
        if vanishes {
            assert!((mean - 1.0).abs() < 5.0 * se + 2e-3, "{model}: glass sphere {mean} +- {se} in a furnace of 1");
        } else {
            assert!(mean < 1.0 - 5.0 * se - 0.01, "{model}: single scattering should darken it: {mean} +- {se}");
        }
    }
}

/// Coated materials (pbrt-v4's coateddiffuse and coatedconductor) over white or
/// lossless bases in a white furnace: a clear coat, smooth or rough with the walk, keeps
/// the energy and the sphere vanishes; a rough coat with single scattering darkens it.
/// (`maxdepth` 200: at pbrt-v4's default of 10 events in the slab a white base under a
/// smooth coat loses 7 % to the truncation, in pbrt-v4 as here.)
#[test]
fn coated_spheres_over_lossless_bases_vanish_in_a_white_furnace() {
    let cases = [
        ("\"coateddiffuse\" \"rgb reflectance\" [1 1 1] \"float thickness\" 1e-5", true),
        (
            "\"coateddiffuse\" \"rgb reflectance\" [1 1 1] \"float thickness\" 1e-5 \"float roughness\" 0.3 \"bool remaproughness\" false \"string multibounce\" \"heitz2016\"",
            true,
        ),
        (
            "\"coateddiffuse\" \"rgb reflectance\" [1 1 1] \"float thickness\" 1e-5 \"float roughness\" 0.6 \"bool remaproughness\" false \"string multibounce\" \"single\"",
            false,
        ),
        (
            "\"coatedconductor\" \"rgb reflectance\" [0.99999 0.99999 0.99999] \"float thickness\" 1e-5 \"float conductor.roughness\" 0.5 \"bool remaproughness\" false",
            true,
        ),
    ];
    for (material, vanishes) in cases {
        let text = furnace_text(&format!("{material} \"integer maxdepth\" 200"));
        let coated = pbrt::parse(&text, "t.pbrt", Path::new(".")).unwrap().scene;
        assert!(coated.materials.iter().any(|m| matches!(m, multibounce_render::Material::Coated(_))));
        let (mean, se) = furnace_interior(&text, 6);
        if vanishes {
            assert!((mean - 1.0).abs() < 5.0 * se + 2e-3, "{material}: {mean} +- {se} in a furnace of 1");
        } else {
            assert!(mean < 1.0 - 5.0 * se - 0.01, "{material}: single scattering should darken it: {mean} +- {se}");
        }
    }
}

/// The principal axis (degrees in [0, 180), from world +x) and the ratio of the principal
/// spreads of a highlight on the plane z = 0: the covariance of the points where the pixel
/// centres' camera rays meet the plane, each weighted by `weight(pixel index, point)`.
fn highlight_axis(scene: &Scene, weight: impl Fn(usize, Vec3) -> f64) -> (f64, f64) {
    let (mut s, mut sx, mut sy, mut sxx, mut syy, mut sxy) = (0.0f64, 0.0, 0.0, 0.0, 0.0, 0.0);
    for j in 0..scene.height {
        for i in 0..scene.width {
            let ray = scene.camera.ray(scene.width, scene.height, i as f32 + 0.5, j as f32 + 0.5);
            let p = ray.o + (-ray.o.z / ray.d.z) * ray.d;
            let w = weight((j * scene.width + i) as usize, p);
            let (x, y) = (f64::from(p.x), f64::from(p.y));
            s += w;
            sx += w * x;
            sy += w * y;
            sxx += w * x * x;
            syy += w * y * y;
            sxy += w * x * y;
        }
    }
    let (mx, my) = (sx / s, sy / s);
    let (cxx, cyy, cxy) = (sxx / s - mx * mx, syy / s - my * my, sxy / s - mx * my);
    // The major axis of the 2x2 covariance and its eigenvalues.
    let angle = 0.5 * (2.0 * cxy).atan2(cxx - cyy);
    let (mean, half) = (0.5 * (cxx + cyy), (0.25 * (cxx - cyy).powi(2) + cxy * cxy).sqrt());
    (angle.to_degrees().rem_euclid(180.0), (mean + half) / (mean - half))
}

/// An anisotropic rough conductor on a quad whose uv axes are turned 30 degrees from the
/// world's: the shading frame's x axis follows dp/du, as pbrt-v4 builds it, so the
/// highlight of a light at the camera is stretched along v (120 degrees) when v is the
/// rougher direction and along u (30 degrees) after the swap. The highlight is the
/// closed-form single-scattering lobe: with wi = wo the half vector at a point is the
/// direction to the light, and D's level sets there are ellipses whose major axis is the
/// rougher tangent direction. A frame built from the normal alone puts the axes at 0 and
/// 90 degrees, 30 degrees off.
#[test]
fn anisotropic_highlight_follows_the_surface_uv_axes() {
    let (c, s) = (30f32.to_radians().cos(), 30f32.to_radians().sin());
    let uv = |x: f32, y: f32| (c * x + s * y, -s * x + c * y);
    let corners = [(-3.0f32, -3.0f32), (3.0, -3.0), (3.0, 3.0), (-3.0, 3.0)];
    let uvs: Vec<String> = corners.iter().map(|&(x, y)| uv(x, y)).map(|(u, v)| format!("{u} {v}")).collect();
    for ((ru, rv), expected) in [((0.05, 0.5), 120.0), ((0.5, 0.05), 30.0)] {
        let text = format!(
            "LookAt 0 0 4  0 0 0  0 1 0\nCamera \"perspective\" \"float fov\" 60\nFilm \"rgb\" \"integer xresolution\" 96 \"integer yresolution\" 96\nPixelFilter \"box\"\nWorldBegin\nLightSource \"point\" \"point3 from\" [0 0 4] \"rgb I\" [10 10 10]\nMaterial \"conductor\" \"string multibounce\" \"single\" \"float uroughness\" {ru} \"float vroughness\" {rv} \"bool remaproughness\" false\nShape \"trianglemesh\" \"point3 P\" [-3 -3 0  3 -3 0  3 3 0  -3 3 0] \"integer indices\" [0 1 2 0 2 3] \"point2 uv\" [{}]\n",
            uvs.join("  ")
        );
        let loaded = pbrt::parse(&text, "t.pbrt", Path::new(".")).unwrap();
        assert!(loaded.warnings.is_empty(), "{:?}", loaded.warnings);
        let mut scene = loaded.scene;
        scene.sampler = PixelSampler::Independent;
        // The closed form of the same picture: single scattering with wi = wo = the
        // direction to the light, in the frame whose x axis is the uv's u, (c, s, 0).
        let single = multibounce::models::Single::new(
            multibounce::Microfacet::new(multibounce::Distribution::Ggx, ru, rv).unwrap(),
            multibounce::Fresnel::One,
        );
        let closed_form = |_: usize, p: Vec3| {
            let d = Vec3::new(0.0, 0.0, 4.0) - p;
            let w = d.normalize();
            let local = Vec3::new(w.x * c + w.y * s, -w.x * s + w.y * c, w.z);
            let f = multibounce::Bsdf::eval(&single, local, local, &mut stream(0, 0)).x;
            f64::from(f * w.z / d.length_squared())
        };
        let (expected_axis, _) = highlight_axis(&scene, closed_form);
        assert!((expected_axis - expected).abs() < 2.0, "closed form {expected_axis} for {expected}");
        // The rendered axis against it, within 5 standard errors (from four independent
        // renders) plus 0.05 degrees for pixel averages against pixel centres.
        let runs: Vec<(f64, f64)> = (5..9u64)
            .map(|seed| {
                let settings = RenderSettings { spp: 4, time: None, seed, max_depth: 1 };
                let img = render(&scene, &settings, &|_| {}, &AtomicBool::new(false)).0.image();
                highlight_axis(&scene, |i, _| f64::from(multibounce_render::luminance(img[i])))
            })
            .collect();
        let offs: Vec<f64> = runs.iter().map(|(a, _)| (a - expected_axis + 90.0).rem_euclid(180.0) - 90.0).collect();
        let mean = offs.iter().sum::<f64>() / 4.0;
        let se = (offs.iter().map(|o| (o - mean).powi(2)).sum::<f64>() / 3.0 / 4.0).sqrt();
        let elongation = runs[0].1;
        assert!(elongation > 2.0, "({ru}, {rv}): the highlight is not elongated ({elongation})");
        assert!(
            mean.abs() < 5.0 * se + 0.05,
            "({ru}, {rv}): axis {mean:+.3} degrees off the closed form's {expected_axis:.3} (standard error {se:.4})"
        );
    }
}

/// The tangent the shading frame is built from: a sphere's dp/du runs along its parallels
/// (pbrt-v4's `(-y, x, 0)` about the centre), a triangle's along its uv's u direction,
/// and an instanced primitive's is turned with the instance.
#[test]
fn dpdu_follows_pbrt_v4_parameterisations() {
    let text = "LookAt 0 -5 0  0 0 0  0 0 1\nCamera \"perspective\"\nWorldBegin\nShape \"sphere\" \"float radius\" 1\nShape \"trianglemesh\" \"point3 P\" [0 0 3  1 0 3  0 1 3] \"integer indices\" [0 1 2] \"point2 uv\" [0 0  0 1  1 0]\nObjectBegin \"s\"\nShape \"sphere\" \"float radius\" 1\nObjectEnd\nAttributeBegin\nTranslate 10 0 0\nRotate 90 1 0 0\nObjectInstance \"s\"\nAttributeEnd\n";
    let scene = pbrt::parse(text, "t.pbrt", Path::new(".")).unwrap().scene;
    let hit = |o: Vec3, d: Vec3| scene.intersect(&Ray { o, d }).unwrap();
    // The sphere seen from -y: hit at (0, -1, 0), dp/du along +x.
    let h = hit(Vec3::new(0.0, -5.0, 0.0), Vec3::Y);
    assert!(scene.dpdu(&h).normalize().dot(Vec3::X) > 0.9999, "{}", scene.dpdu(&h));
    // The triangle: u = y there, so dp/du is +y.
    let h = hit(Vec3::new(0.2, 0.2, 5.0), -Vec3::Z);
    assert!(scene.dpdu(&h).normalize().dot(Vec3::Y) > 0.9999, "{}", scene.dpdu(&h));
    // The instance turned 90 degrees about x: world (10, 0, -1) is object (0, -1, 0),
    // where dp/du is object +x, which the turn keeps: world +x.
    let h = hit(Vec3::new(10.0, 0.0, -5.0), Vec3::Z);
    assert!(scene.dpdu(&h).normalize().dot(Vec3::X).abs() > 0.9999, "{}", scene.dpdu(&h));
}
