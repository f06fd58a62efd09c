//! The parts of pbrt-v4's format that real scene files use: every directive parses (what
//! is not rendered warns with its line), and each supported feature renders what it
//! should. One small scene per feature, written here.

use glam::Vec3;
use multibounce_render::geometry::Primitive;
use multibounce_render::{Light, Material, RenderSettings, Scene, pbrt, render};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

fn parse(text: &str) -> pbrt::Loaded {
    parse_in(text, Path::new("tests/data"))
}

fn parse_in(text: &str, dir: &Path) -> pbrt::Loaded {
    pbrt::parse(text, "t.pbrt", dir).unwrap_or_else(|e| panic!("{e}"))
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mb-real-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn mean_image(scene: &Scene, spp: u32, max_depth: u32) -> f64 {
    let settings = RenderSettings { spp, time: None, seed: 1, max_depth };
    let (acc, _) = render(scene, &settings, &|_| {}, &AtomicBool::new(false));
    let img = acc.image();
    img.iter().map(|c| f64::from(c.x + c.y + c.z) / 3.0).sum::<f64>() / img.len() as f64
}

/// Every directive and parameter type of pbrt-v4's format parses: textures (three
/// names), media (two), options, colour spaces, attributes, motion, instancing, named
/// coordinate systems, texture-typed parameters; what is not rendered warns with its line.
#[test]
fn every_directive_of_the_format_parses_and_what_is_skipped_warns_with_its_line() {
    let loaded = parse(
        r#"Option "bool disablepixeljitter" true
ColorSpace "srgb"
LookAt 0 -5 2  0 0 0.5  0 0 1
CoordinateSystem "mycam"
Camera "perspective" "float fov" 40
Film "rgb" "integer xresolution" 8 "integer yresolution" 8
WorldBegin
Attribute "shape" "float radius" 0.5
Texture "checks" "spectrum" "checkerboard" "float uscale" 8 "rgb tex1" [1 0 0] "rgb tex2" [0 0 1]
Texture "rough" "float" "constant" "float value" 0.3
Texture "half" "spectrum" "scale" "texture tex" "checks" "float scale" 0.5
MakeNamedMedium "fog" "string type" "homogeneous" "rgb sigma_a" [1 1 1]
MediumInterface "" "fog"
MediumInterface "fog"
LightSource "infinite" "rgb L" [1 1 1]
ActiveTransform StartTime
Translate 0 0 0
ActiveTransform EndTime
Translate 100 0 0
ActiveTransform All
TransformTimes 0 1
MakeNamedMaterial "floor" "string type" "diffuse" "texture reflectance" "checks"
MakeNamedMaterial "dim" "string type" "diffuse" "texture reflectance" "half"
MakeNamedMaterial "metal" "string type" "conductor" "texture roughness" "rough" "bool remaproughness" false
    "spectrum eta" "metal-Au-eta" "spectrum k" "metal-Au-k"
NamedMaterial "floor"
Shape "sphere"
CoordSysTransform "mycam"
CoordSysTransform "camera"
ReverseOrientation
NamedMaterial "metal"
Shape "sphere"
"#,
    );
    let all = loaded.warnings.join("\n");
    for needle in [
        "t.pbrt:1: Option \"bool disablepixeljitter\"",
        "t.pbrt:8: Attribute \"shape\"",
        "t.pbrt:12: participating media",
        "t.pbrt:16: ActiveTransform StartTime",
    ] {
        assert!(all.contains(needle), "missing '{needle}' in:\n{all}");
    }
    // The checkerboard and half of it through the scale texture, evaluated per point.
    let textured: Vec<_> = loaded
        .scene
        .materials
        .iter()
        .filter_map(|m| if let Material::TexturedDiffuse(t) = m { Some(t.clone()) } else { None })
        .collect();
    assert_eq!(textured.len(), 2);
    let at = |u: f32| textured.iter().map(|t| t.eval(glam::Vec2::new(u, 0.01))).collect::<Vec<_>>();
    assert_eq!(at(0.01), vec![multibounce::Rgb::new(1.0, 0.0, 0.0), multibounce::Rgb::new(0.5, 0.0, 0.0)]);
    assert_eq!(at(0.13), vec![multibounce::Rgb::new(0.0, 0.0, 1.0), multibounce::Rgb::new(0.0, 0.0, 0.5)]);
    let alpha = loaded.scene.materials.iter().find_map(|m| match m {
        Material::Conductor(c) => Some(c.params.microfacet.alpha()),
        _ => None,
    });
    assert_eq!(alpha, Some((0.3, 0.3)), "the constant roughness texture");
    // The EndTime translation is not applied: the spheres stay at the origin.
    for p in &loaded.scene.primitives {
        if let Primitive::Sphere { center, .. } = p {
            assert!(center.x.abs() < 20.0, "an end-time transform moved a sphere: {center}");
        }
    }
}

/// An undefined texture or instance is an error with its line, not a silent default.
#[test]
fn undefined_textures_and_instances_fail_with_their_line() {
    for (text, line) in [
        ("WorldBegin\nMaterial \"diffuse\" \"texture reflectance\" \"nope\"\n", 2),
        ("WorldBegin\n\nObjectInstance \"nope\"\n", 3),
        ("WorldBegin\nTexture \"t\" \"spectrum\"\n", 2),
    ] {
        let e = pbrt::parse(text, "t.pbrt", Path::new(".")).err().unwrap_or_else(|| panic!("accepted: {text}"));
        assert!(e.to_string().starts_with(&format!("t.pbrt:{line}: ")), "{e}");
    }
}

/// An instanced mesh equals the same mesh copied with the instance's transform applied
/// after the definition's: every ray hits both at the same distance, point and normal.
/// The definition is stored once (its own BVH), however many instances place it.
#[test]
fn an_instance_equals_the_copied_mesh() {
    let mesh = r#"Shape "trianglemesh" "point3 P" [0 0 0 1 0 0 0 1 0] "integer indices" [0 1 2]
Shape "sphere" "float radius" 0.25"#;
    let instanced = parse(&format!(
        "WorldBegin\nObjectBegin \"m\"\nScale 2 2 2\n{mesh}\nObjectEnd\nAttributeBegin\nTranslate 1 2 3\nRotate 30 0 0 1\nObjectInstance \"m\"\nAttributeEnd\nObjectInstance \"m\"\n"
    ));
    let copied = parse(&format!(
        "WorldBegin\nAttributeBegin\nTranslate 1 2 3\nRotate 30 0 0 1\nScale 2 2 2\n{mesh}\nAttributeEnd\nAttributeBegin\nScale 2 2 2\n{mesh}\nAttributeEnd\n"
    ));
    let (a, b) = (&instanced.scene, &copied.scene);
    assert_eq!((a.primitives.len(), a.instances.len(), a.prototypes.len()), (2, 2, 1));
    assert_eq!(b.primitives.len(), 4);
    let mut rng = multibounce::sampling::stream(3, 0);
    let mut u = || multibounce::sampling::uniform(&mut rng);
    let mut hits = 0;
    for _ in 0..20_000 {
        let o = Vec3::new(u() * 8.0 - 2.0, u() * 8.0 - 2.0, 8.0);
        let target = Vec3::new(u() * 5.0 - 1.0, u() * 5.0 - 1.0, u() * 5.0);
        let ray = multibounce_render::geometry::Ray { o, d: (target - o).normalize() };
        match (a.intersect(&ray), b.intersect(&ray)) {
            (Some(x), Some(y)) => {
                assert!((x.t - y.t).abs() < 1e-4 * y.t, "{} against {}", x.t, y.t);
                assert!((x.p - y.p).length() < 1e-3 && x.ng.dot(y.ng) > 0.9999, "{x:?} against {y:?}");
                // Triangles: the same surface coordinates. (A sphere's uv is pbrt's, in its
                // object space: the instance keeps the rotation a copy would lose.)
                assert!(x.bary.distance(y.bary) < 1e-3, "{x:?} against {y:?}");
                hits += 1;
            }
            (None, None) => {}
            (x, y) => panic!("instanced {x:?} against copied {y:?}"),
        }
        assert_eq!(a.occluded(&ray, 1e30), b.occluded(&ray, 1e30));
    }
    assert!(hits > 500, "{hits}");
}

/// A gzipped PLY (`.ply.gz`, as pbrt-v4's official scenes ship them) gives the same mesh
/// as the plain file.
#[test]
fn a_gzipped_ply_equals_the_plain_ply() {
    use std::io::Write;
    let dir = temp_dir("ply");
    let ply = "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n";
    std::fs::write(dir.join("quad.ply"), ply).unwrap();
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    gz.write_all(ply.as_bytes()).unwrap();
    std::fs::write(dir.join("quad.ply.gz"), gz.finish().unwrap()).unwrap();
    let load = |f: &str| parse_in(&format!("WorldBegin\nShape \"plymesh\" \"string filename\" \"{f}\"\n"), &dir).scene;
    let (plain, gzipped) = (load("quad.ply"), load("quad.ply.gz"));
    assert_eq!(plain.primitives.len(), 2);
    assert_eq!(format!("{:?}", plain.primitives), format!("{:?}", gzipped.primitives));
    std::fs::remove_dir_all(&dir).ok();
}

/// A one-sided emitter facing away from the camera is dark; `ReverseOrientation` turns
/// its light towards the camera.
#[test]
fn reverse_orientation_decides_which_side_an_emitter_lights() {
    let scene = |reverse: &str| {
        parse(&format!(
            r#"LookAt 0 0 -5  0 0 0  0 1 0
Camera "perspective" "float fov" 10
Film "rgb" "integer xresolution" 4 "integer yresolution" 4
PixelFilter "box"
WorldBegin
{reverse}
AreaLightSource "diffuse" "rgb L" [2 2 2]
Shape "trianglemesh" "point3 P" [-5 -5 0 5 -5 0 5 5 0 -5 5 0] "integer indices" [0 1 2 0 2 3]
"#
        ))
        .scene
    };
    // The quad's normal (counter-clockwise from +z) is +z, away from the camera at -z.
    assert_eq!(mean_image(&scene(""), 4, 0), 0.0);
    assert!((mean_image(&scene("ReverseOrientation"), 4, 0) - 2.0).abs() < 1e-5);
}

/// `CoordSysTransform "camera"` puts a light in camera space: pbrt-v4 files use it for
/// headlights (a distant light along the view direction).
#[test]
fn coordinate_system_camera_places_lights_in_camera_space() {
    let loaded = parse(
        "LookAt 0 -5 0  0 0 0  0 0 1\nCamera \"perspective\"\nWorldBegin\nAttributeBegin\nCoordSysTransform \"camera\"\nLightSource \"distant\" \"point3 from\" [0 0 0] \"point3 to\" [0 0 1]\nAttributeEnd\n",
    );
    let Some(Light::Distant { to_light, .. }) = loaded.scene.lights.first() else { panic!("no distant light") };
    // The light travels along the view direction (+y): it arrives from -y.
    assert!((*to_light - Vec3::new(0.0, -1.0, 0.0)).length() < 1e-5, "{to_light}");
}

/// A spot light lights a diffuse floor with `I / d^2` inside its cone (rendered against the
/// closed form `albedo / pi * I cos / d^2`) and nothing outside it.
#[test]
fn a_spot_light_lights_its_cone_only() {
    let scene = |to: &str| {
        parse(&format!(
            r#"LookAt 0 0 10  0 0 0  0 1 0
Camera "perspective" "float fov" 1
Film "rgb" "integer xresolution" 4 "integer yresolution" 4
PixelFilter "box"
WorldBegin
LightSource "spot" "rgb I" [8 8 8] "point3 from" [0 0 2] "point3 to" [{to}] "float coneangle" 20 "float conedeltaangle" 5
Material "diffuse" "rgb reflectance" [0.5 0.5 0.5]
Shape "trianglemesh" "point3 P" [-9 -9 0 9 -9 0 9 9 0 -9 9 0] "integer indices" [0 1 2 0 2 3]
"#
        ))
        .scene
    };
    let lit = mean_image(&scene("0 0 0"), 4, 1);
    let expect = 0.5 / std::f64::consts::PI * 8.0 / 4.0;
    // The image spans +-0.09 around the centre, where cos / d^2 falls by 0.2 % on average.
    assert!((lit - expect).abs() < 5e-3 * expect, "{lit} against {expect}");
    assert_eq!(mean_image(&scene("5 0 0"), 4, 1), 0.0, "the floor below lies outside the tilted cone");
}

/// Spectra: named glasses give their index at 550 nm to a dielectric, inline
/// wavelength-value pairs and `.spd` files are interpolated, an unknown name warns.
#[test]
fn spectra_become_the_renderers_values() {
    let eta_of = |spec: &str| {
        let loaded = parse(&format!("WorldBegin\nMaterial \"dielectric\" \"spectrum eta\" {spec}\n"));
        let eta = loaded.scene.materials.iter().find_map(|m| match m {
            Material::Dielectric(d) => Some(d.eta),
            _ => None,
        });
        (eta.unwrap(), loaded.warnings)
    };
    assert!((eta_of("\"glass-BK7\"").0 - 1.5185).abs() < 1e-4);
    assert!((eta_of("\"glass-F11\"").0 - 1.7909).abs() < 1e-4);
    assert!((eta_of("[400 1.4 700 1.7]").0 - 1.55).abs() < 1e-5, "interpolated at 550 nm");
    let (eta, warnings) = eta_of("\"glass-unobtainium\"");
    assert_eq!(eta, 1.5);
    assert!(warnings.iter().any(|w| w.contains("glass-unobtainium")), "{warnings:?}");
    let dir = temp_dir("spd");
    std::fs::write(dir.join("n.spd"), "# a comment\n400 1.2\n700 1.8\n").unwrap();
    let loaded = parse_in("WorldBegin\nMaterial \"dielectric\" \"spectrum eta\" \"n.spd\"\n", &dir);
    let eta =
        loaded.scene.materials.iter().find_map(|m| if let Material::Dielectric(d) = m { Some(d.eta) } else { None });
    assert!((eta.unwrap() - 1.5).abs() < 1e-5);
    std::fs::remove_dir_all(&dir).ok();
}

/// A blackbody emitter has luminance 1 (as pbrt-v4 normalises light spectra) and the
/// colour of its temperature: near white at 6500 K, red above blue at 2700 K.
#[test]
fn blackbody_emission_has_the_colour_of_its_temperature() {
    let emission = |t: f64| {
        let loaded = parse(&format!("WorldBegin\nAreaLightSource \"diffuse\" \"blackbody L\" {t}\nShape \"sphere\"\n"));
        loaded.scene.objects[0].emission.unwrap()
    };
    let lum = |c: multibounce::Rgb| 0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z;
    for t in [2700.0, 6500.0, 10000.0] {
        assert!((lum(emission(t)) - 1.0).abs() < 0.03, "{t} K: {}", emission(t));
    }
    let d65 = emission(6500.0);
    assert!(d65.min_element() > 0.85 && d65.max_element() < 1.15, "6500 K: {d65}");
    let warm = emission(2700.0);
    assert!(warm.x > 1.2 * warm.y && warm.y > 1.2 * warm.z, "2700 K: {warm}");
}

/// Disks and cylinders become triangle meshes with pbrt's normals and the right area.
#[test]
fn disks_and_cylinders_are_meshes_of_the_right_area() {
    let area = |shape: &str| {
        let s = parse(&format!("WorldBegin\nShape {shape}\n")).scene;
        let normals_up = s.primitives.iter().all(|p| match p {
            Primitive::Triangle { p, .. } => (p[1] - p[0]).cross(p[2] - p[0]).z >= -1e-9,
            Primitive::Sphere { .. } => false,
        });
        (s.primitives.iter().map(Primitive::area).sum::<f32>(), normals_up)
    };
    let (disk, up) = area("\"disk\" \"float radius\" 2");
    assert!((disk - 4.0 * std::f32::consts::PI).abs() < 1e-3 * disk, "disk area {disk}");
    assert!(up, "a disk's normal is +z");
    let (cyl, _) = area("\"cylinder\" \"float radius\" 1 \"float zmin\" 0 \"float zmax\" 2");
    assert!((cyl - 4.0 * std::f32::consts::PI).abs() < 1e-3 * cyl, "cylinder area {cyl}");
}

/// A diffuse floor under an equal-area environment map (pbrt-v4's layout, rotated by
/// the light's transform) reflects `albedo / pi` times the map's irradiance, integrated
/// here over a fine grid of the square (each point the same solid angle). Importance
/// sampling the map and BSDF sampling are combined by MIS; a sun-like texel would make any
/// error in either density show.
#[test]
fn an_equal_area_environment_map_lights_a_floor_with_its_irradiance() {
    use multibounce_render::envmap::square_to_sphere;
    let dir = temp_dir("envmap");
    let n = 16u32;
    let texel = |x: u32, y: u32| if (x, y) == (9, 6) { 60.0f32 } else { 0.2 + 0.05 * ((x * 3 + y) % 5) as f32 };
    let mut pfm = format!("PF\n{n} {n}\n-1.0\n").into_bytes();
    for y in (0..n).rev() {
        for x in 0..n {
            for _ in 0..3 {
                pfm.extend_from_slice(&texel(x, y).to_le_bytes());
            }
        }
    }
    std::fs::write(dir.join("sky.pfm"), pfm).unwrap();
    let scene = parse_in(
        r#"LookAt 0 0 10  0 0 0  0 1 0
Camera "perspective" "float fov" 1
Film "rgb" "integer xresolution" 4 "integer yresolution" 4
PixelFilter "box"
WorldBegin
AttributeBegin
Rotate 30 1 0 0
LightSource "infinite" "string filename" "sky.pfm"
AttributeEnd
Material "diffuse" "rgb reflectance" [0.5 0.5 0.5]
Shape "trianglemesh" "point3 P" [-50 -50 0 50 -50 0 50 50 0 -50 50 0] "integer indices" [0 1 2 0 2 3]
"#,
        &dir,
    )
    .scene;
    // Irradiance: the light's +z is rotated 30 degrees about x into the world.
    let rot = glam::Mat3::from_rotation_x(30f32.to_radians());
    let m = 8 * n;
    let mut e = 0.0f64;
    for i in 0..m {
        for j in 0..m {
            let uv = glam::Vec2::new((i as f32 + 0.5) / m as f32, (j as f32 + 0.5) / m as f32);
            let d = rot * square_to_sphere(uv);
            e += f64::from(texel(i / 8, j / 8) * d.z.max(0.0));
        }
    }
    e *= 4.0 * std::f64::consts::PI / f64::from(m * m);
    let expect = 0.5 / std::f64::consts::PI * e;
    let settings = RenderSettings { spp: 1024, time: None, seed: 3, max_depth: 1 };
    let (acc, _) = render(&scene, &settings, &|_| {}, &AtomicBool::new(false));
    let img = acc.image();
    let var = acc.variance();
    let got = img.iter().map(|c| f64::from(c.x)).sum::<f64>() / img.len() as f64;
    let se = (var.iter().sum::<f64>() / (img.len() * img.len()) as f64).sqrt();
    assert!((got - expect).abs() < 5.0 * se + 2e-3 * expect, "{got} +- {se} against {expect}");
    std::fs::remove_dir_all(&dir).ok();
}

/// pbrt-v4's `interface` material (a medium boundary) lets light through unchanged: a
/// sphere of it in front of the sky is invisible at any depth.
#[test]
fn an_interface_material_is_a_pass_through_boundary() {
    let scene = parse(
        "LookAt 0 -4 0  0 0 0  0 0 1\nCamera \"perspective\" \"float fov\" 20\nFilm \"rgb\" \"integer xresolution\" 8 \"integer yresolution\" 8\nPixelFilter \"box\"\nWorldBegin\nLightSource \"infinite\" \"rgb L\" [0.3 0.3 0.3]\nMaterial \"interface\"\nShape \"sphere\" \"float radius\" 1\n",
    )
    .scene;
    assert!((mean_image(&scene, 4, 5) - 0.3).abs() < 1e-5);
}

/// A checkerboard texture on a mesh with `uv` shows its two values where the mapping puts
/// them: each pixel of a floor under a constant sky (depth 1: the pixel is the albedo)
/// against the check its centre's hit point lies in, by the mesh's uv.
#[test]
fn a_checkerboard_floor_shows_its_two_values_in_the_expected_pixels() {
    let scene = parse(
        r#"LookAt 0 0 10  0 0 0  0 1 0
Camera "perspective" "float fov" 12
Film "rgb" "integer xresolution" 16 "integer yresolution" 16
PixelFilter "box"
WorldBegin
LightSource "infinite" "rgb L" [1 1 1]
Texture "checks" "spectrum" "checkerboard" "float uscale" 2 "float vscale" 2 "rgb tex1" [0.8 0.8 0.8] "rgb tex2" [0.1 0.1 0.1]
Material "diffuse" "texture reflectance" "checks"
Shape "trianglemesh" "point3 P" [-1 -1 0 1 -1 0 1 1 0 -1 1 0] "integer indices" [0 1 2 0 2 3] "point2 uv" [0 0 1 0 1 1 0 1]
"#,
    )
    .scene;
    let settings = RenderSettings { spp: 16, time: None, seed: 2, max_depth: 1 };
    let (acc, _) = render(&scene, &settings, &|_| {}, &AtomicBool::new(false));
    let img = acc.image();
    let (mut light, mut dark) = (0, 0);
    for y in 0..16u32 {
        for x in 0..16u32 {
            let Some(hit) = scene.intersect(&scene.camera.ray(16, 16, x as f32 + 0.5, y as f32 + 0.5)) else {
                continue;
            };
            let (u, v) = ((hit.p.x + 1.0) / 2.0, (hit.p.y + 1.0) / 2.0);
            // Skip pixels that straddle a check boundary (u or v near 0.5) or the edge.
            if (u - 0.5).abs() < 0.06 || (v - 0.5).abs() < 0.06 || u.min(v) < 0.04 || u.max(v) > 0.96 {
                continue;
            }
            let expect = if ((2.0 * u).floor() + (2.0 * v).floor()) as i32 % 2 == 0 { 0.8 } else { 0.1 };
            let got = img[(y * 16 + x) as usize].x;
            assert!((got - expect).abs() < 1e-3, "pixel ({x}, {y}) at uv ({u}, {v}): {got}, expected {expect}");
            if expect > 0.5 { light += 1 } else { dark += 1 }
        }
    }
    assert!(light > 20 && dark > 20, "{light} light and {dark} dark pixels checked");
}

/// A roughness map: a conductor whose roughness is a checkerboard of 0.05 and 0.6 renders,
/// inside each check, exactly what the uniform material of that roughness renders (same
/// seed and streams; the model is built at each hit by value).
#[test]
fn a_roughness_map_renders_each_check_as_the_uniform_material() {
    let scene = |rough: &str| {
        parse(&format!(
            r#"LookAt 0 -3 8  0 0 0  0 0 1
Camera "perspective" "float fov" 14
Film "rgb" "integer xresolution" 16 "integer yresolution" 16
PixelFilter "box"
Sampler "independent"
WorldBegin
LightSource "infinite" "rgb L" [0.2 0.25 0.3]
LightSource "distant" "point3 from" [0 3 8] "point3 to" [0 0 0] "rgb L" [2 2 2]
Texture "r" "float" "checkerboard" "float uscale" 2 "float vscale" 2 "float tex1" 0.05 "float tex2" 0.6
Material "conductor" "spectrum eta" "metal-Au-eta" "spectrum k" "metal-Au-k" {rough} "bool remaproughness" false
Shape "trianglemesh" "point3 P" [-1 -1 0 1 -1 0 1 1 0 -1 1 0] "integer indices" [0 1 2 0 2 3] "point2 uv" [0 0 1 0 1 1 0 1]
"#
        ))
        .scene
    };
    let textured = scene("\"texture roughness\" \"r\"");
    assert!(matches!(textured.materials.last(), Some(Material::TexturedRoughness(_))));
    let settings = RenderSettings { spp: 4, time: None, seed: 7, max_depth: 2 };
    let img = |s: &Scene| render(s, &settings, &|_| {}, &AtomicBool::new(false)).0.image();
    let (tex, smooth, rough) =
        (img(&textured), img(&scene("\"float roughness\" 0.05")), img(&scene("\"float roughness\" 0.6")));
    let mut checked = [0, 0];
    for y in 0..16u32 {
        for x in 0..16u32 {
            // The pixel's footprint must lie inside one check.
            let corners: Vec<Option<(f32, f32)>> = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)]
                .iter()
                .map(|(dx, dy)| {
                    textured
                        .intersect(&textured.camera.ray(16, 16, x as f32 + dx, y as f32 + dy))
                        .map(|h| ((h.p.x + 1.0) / 2.0, (h.p.y + 1.0) / 2.0))
                })
                .collect();
            let Some(cells) = corners
                .iter()
                .map(|c| c.map(|(u, v)| ((2.0 * u).floor() + (2.0 * v).floor()) as i32 % 2))
                .collect::<Option<Vec<i32>>>()
            else {
                continue;
            };
            if cells.iter().any(|c| *c != cells[0]) {
                continue;
            }
            let i = (y * 16 + x) as usize;
            let expect = if cells[0] == 0 { smooth[i] } else { rough[i] };
            assert!(
                (tex[i] - expect).abs().max_element() <= 1e-6 * expect.max_element().max(1e-3),
                "pixel ({x}, {y}): {} against {}",
                tex[i],
                expect
            );
            checked[cells[0] as usize] += 1;
        }
    }
    assert!(checked[0] > 10 && checked[1] > 10, "pixels checked: {checked:?}");
    // And the two uniform renders differ there: the test can fail.
    assert!(smooth.iter().zip(&rough).any(|(a, b)| (*a - *b).abs().max_element() > 1e-2));
}

/// `loopsubdiv` is subdivided `levels` times (four triangles per triangle per level) and
/// rendered with smooth normals; a bad level or index is an error with its line.
#[test]
fn loopsubdiv_is_subdivided() {
    let octahedron = "\"point3 P\" [1 0 0 -1 0 0 0 1 0 0 -1 0 0 0 1 0 0 -1] \"integer indices\" [0 2 4 2 1 4 1 3 4 3 0 4 2 0 5 1 2 5 3 1 5 0 3 5]";
    let loaded = parse(&format!("WorldBegin\nShape \"loopsubdiv\" \"integer levels\" 2 {octahedron}\n"));
    assert_eq!(loaded.scene.primitives.len(), 8 * 16);
    assert!(loaded.warnings.iter().all(|w| !w.contains("loopsubdiv")), "{:?}", loaded.warnings);
    let e = pbrt::parse(
        &format!("WorldBegin\n\nShape \"loopsubdiv\" \"integer levels\" 12 {octahedron}\n"),
        "t.pbrt",
        Path::new("."),
    );
    assert_eq!(e.err().map(|e| e.line), Some(3));
    let e = pbrt::parse(
        "WorldBegin\nShape \"loopsubdiv\" \"point3 P\" [0 0 0 1 0 0 0 1 0] \"integer indices\" [0 1 5]\n",
        "t.pbrt",
        Path::new("."),
    );
    assert!(e.err().is_some_and(|e| e.to_string().contains("not a vertex")));
}
