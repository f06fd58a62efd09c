//! # multibounce-capi
//!
//! The C API of the `multibounce` models: an opaque handle made from the same names and
//! values as the command line (model, distribution, roughness, Fresnel, bounce limit),
//! then `eval`, `pdf`, `eval_pdf` and `sample` in the local shading frame (`+z` the
//! normal; every direction points away from the surface), and `free`. The header
//! `include/multibounce.h` is generated from this file by cbindgen and committed; a test
//! checks that it is current.
//!
//! No hidden state: every stochastic call takes a `(seed, stream)` pair and draws from
//! the stream `multibounce::sampling::stream(seed, stream)`, so the same arguments give
//! the same result on any thread. A handle is immutable after creation and may be shared
//! between threads. Errors are return codes with a message written into the caller's
//! buffer; no function panics across the boundary (a panic would abort, and none is
//! reachable from valid or invalid input: inputs are checked by the library's `Bsdf`).

use multibounce::models::{Options, build_named};
use multibounce::sampling::stream;
use multibounce::{Bsdf, BsdfFlags, SampleValues, TransportMode};
use std::ffi::{CStr, c_char};

/// Success.
pub const MB_OK: i32 = 0;
/// An argument was refused; the message says which and what is accepted.
pub const MB_INVALID_ARGUMENT: i32 = 1;
/// A required pointer was null.
pub const MB_NULL_POINTER: i32 = 2;
/// No sample: the direction is absorbed or masked (not an error of the caller).
pub const MB_NO_SAMPLE: i32 = 3;

/// Radiance transport (paths from the camera): the default.
pub const MB_RADIANCE: i32 = 0;
/// Importance transport (paths from the lights): the adjoint BSDF.
pub const MB_IMPORTANCE: i32 = 1;

/// A direction or any three floats.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MbVec3 {
    pub x: f32,
    pub y: f32,
    pub z: f32,
}

/// One sampled direction.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MbSample {
    /// The sampled direction, unit length.
    pub wo: MbVec3,
    /// `f |cos theta_o| / pdf`, per RGB channel (for the stochastic models an unbiased
    /// estimate of it).
    pub weight: MbVec3,
    /// The density for multiple importance sampling.
    pub pdf: f32,
    /// 1 when `pdf` is the exact density of `wo`; 0 for the stochastic walks, whose pdf is
    /// an approximation to use only in MIS weights (pbrt-v4's `pdfIsProportional`).
    pub pdf_is_density: i32,
    /// 1 when `wo` is on the other side of the surface (a rough dielectric's refraction).
    pub transmission: i32,
    /// Microfacet bounces of the sampled path.
    pub bounces: u32,
    /// The index of refraction on `wo`'s side relative to `wi`'s (pbrt-v4's
    /// `BSDFSample::eta`): 1 for a reflection. Radiance transport divides a refraction's
    /// weight by `eta^2`; a path tracer's Russian roulette should multiply it back.
    pub eta: f32,
}

/// An immutable BSDF.
pub struct MbBsdf {
    bsdf: Box<dyn Bsdf>,
}

fn vec3(v: MbVec3) -> glam::Vec3 {
    glam::Vec3::new(v.x, v.y, v.z)
}

fn mb_vec3(v: glam::Vec3) -> MbVec3 {
    MbVec3 { x: v.x, y: v.y, z: v.z }
}

fn mb_rgb(c: multibounce::Rgb) -> MbVec3 {
    MbVec3 { x: c.x, y: c.y, z: c.z }
}

fn mode(m: i32) -> TransportMode {
    if m == MB_IMPORTANCE { TransportMode::Importance } else { TransportMode::Radiance }
}

/// Copies `message` into `err` (`err_len` bytes, NUL-terminated, cut to fit).
unsafe fn write_error(err: *mut c_char, err_len: usize, message: &str) {
    if err.is_null() || err_len == 0 {
        return;
    }
    let n = message.len().min(err_len - 1);
    // SAFETY: the caller promises `err` points to `err_len` writable bytes.
    unsafe {
        std::ptr::copy_nonoverlapping(message.as_ptr().cast::<c_char>(), err, n);
        *err.add(n) = 0;
    }
}

/// A C string argument, or an error message.
unsafe fn text<'a>(p: *const c_char, what: &str) -> Result<&'a str, String> {
    if p.is_null() {
        return Err(format!("{what}: null pointer"));
    }
    // SAFETY: the caller promises a NUL-terminated string.
    unsafe { CStr::from_ptr(p) }.to_str().map_err(|_| format!("{what}: not UTF-8"))
}

fn make(
    model: &str,
    distribution: &str,
    alpha_x: f32,
    alpha_y: f32,
    fresnel: &str,
    max_bounces: u32,
) -> Result<MbBsdf, String> {
    let bsdf = build_named(model, distribution, (alpha_x, alpha_y), fresnel, max_bounces, Options::default())
        .map_err(|e| e.to_string())?;
    Ok(MbBsdf { bsdf })
}

/// Creates a BSDF: `model` one of cui2023, heitz2016, bitterli2022, wang2022, single,
/// kulla-conty, turquin, tabulated; `distribution` ggx or beckmann; roughness `alpha_x`,
/// `alpha_y` in [1e-4, 4]; `fresnel` as the command line spells it (one, Au, Ag, Cu, Al,
/// Cr, Fe, Ti, Ni, schlick:R,G,B, conductor:ETA_R,ETA_G,ETA_B:K_R,K_G,K_B, and
/// dielectric:ETA for the models with a dielectric version: single, heitz2016, cui2023 and
/// tabulated); `max_bounces` in 1..=256 (10 is the default elsewhere).
///
/// On success writes the handle to `*out` and returns `MB_OK`; otherwise returns an error
/// code, leaves `*out` null and writes a message into `err` (`err_len` bytes; may be null).
///
/// # Safety
/// The strings must be NUL-terminated; `out` must be writable; `err`, when not null, must
/// point to `err_len` writable bytes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn mb_bsdf_new(
    model: *const c_char,
    distribution: *const c_char,
    alpha_x: f32,
    alpha_y: f32,
    fresnel: *const c_char,
    max_bounces: u32,
    out: *mut *mut MbBsdf,
    err: *mut c_char,
    err_len: usize,
) -> i32 {
    if out.is_null() {
        // SAFETY: forwarded from the caller.
        unsafe { write_error(err, err_len, "out: null pointer") };
        return MB_NULL_POINTER;
    }
    // SAFETY: `out` is not null and writable by contract.
    unsafe { *out = std::ptr::null_mut() };
    // SAFETY: the strings are NUL-terminated by contract.
    let args = unsafe { (text(model, "model"), text(distribution, "distribution"), text(fresnel, "fresnel")) };
    let result = match args {
        (Ok(m), Ok(d), Ok(f)) => make(m, d, alpha_x, alpha_y, f, max_bounces),
        (Err(e), ..) | (_, Err(e), _) | (.., Err(e)) => {
            // SAFETY: forwarded from the caller.
            unsafe { write_error(err, err_len, &e) };
            return MB_NULL_POINTER;
        }
    };
    match result {
        Ok(b) => {
            // SAFETY: as above.
            unsafe { *out = Box::into_raw(Box::new(b)) };
            MB_OK
        }
        Err(e) => {
            // SAFETY: forwarded from the caller.
            unsafe { write_error(err, err_len, &e) };
            MB_INVALID_ARGUMENT
        }
    }
}

/// Frees a BSDF made by [`mb_bsdf_new`] (null is ignored).
///
/// # Safety
/// `bsdf` must come from [`mb_bsdf_new`] and not be used afterwards.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn mb_bsdf_free(bsdf: *mut MbBsdf) {
    if !bsdf.is_null() {
        // SAFETY: made by Box::into_raw in mb_bsdf_new.
        drop(unsafe { Box::from_raw(bsdf) });
    }
}

/// `f(wi, wo)` (without the cosine) in transport `mode` (`MB_RADIANCE` or
/// `MB_IMPORTANCE`); the stochastic models draw from stream `(seed, stream)`. Zero for
/// invalid directions (not unit, NaN, on the horizon, or below it for a reflection model)
/// and a null handle.
///
/// # Safety
/// `bsdf` must be null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn mb_bsdf_eval(
    bsdf: *const MbBsdf,
    wi: MbVec3,
    wo: MbVec3,
    mode_: i32,
    seed: u64,
    stream_: u64,
) -> MbVec3 {
    // SAFETY: null or live by contract.
    let Some(b) = (unsafe { bsdf.as_ref() }) else { return MbVec3::default() };
    let mut rng = stream(seed, stream_);
    mb_rgb(b.bsdf.eval_with(vec3(wi), vec3(wo), mode(mode_), &mut rng, &mut []))
}

/// The MIS density of `wo` given `wi` (per unit solid angle); 0 for invalid input.
///
/// # Safety
/// `bsdf` must be null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn mb_bsdf_pdf(bsdf: *const MbBsdf, wi: MbVec3, wo: MbVec3) -> f32 {
    // SAFETY: null or live by contract.
    let Some(b) = (unsafe { bsdf.as_ref() }) else { return 0.0 };
    b.bsdf.pdf(vec3(wi), vec3(wo))
}

/// Samples `wo` given `wi` from the sample values `uc` (lobe choice) and `u0`, `u1` (in
/// [0, 1), e.g. from a low-discrepancy sampler), the stochastic walks drawing the rest of
/// their numbers from stream `(seed, stream)`. Returns `MB_OK` and fills `*out`, or
/// `MB_NO_SAMPLE` (absorbed or masked), `MB_INVALID_ARGUMENT` (bad `wi` or sample values)
/// or `MB_NULL_POINTER`.
///
/// # Safety
/// `bsdf` must be null or a live handle; `out` must be null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn mb_bsdf_sample(
    bsdf: *const MbBsdf,
    wi: MbVec3,
    uc: f32,
    u0: f32,
    u1: f32,
    mode_: i32,
    seed: u64,
    stream_: u64,
    out: *mut MbSample,
) -> i32 {
    // SAFETY: null or live by contract.
    let (Some(b), false) = (unsafe { bsdf.as_ref() }, out.is_null()) else { return MB_NULL_POINTER };
    let u = SampleValues { uc, u: [u0, u1] };
    let w = vec3(wi);
    if !u.is_valid() || !multibounce::bsdf::usable(w) {
        return MB_INVALID_ARGUMENT;
    }
    let mut rng = stream(seed, stream_);
    match b.bsdf.sample_with(w, u, mode(mode_), &mut rng) {
        Some(s) => {
            let sample = MbSample {
                wo: mb_vec3(s.wo),
                weight: mb_rgb(s.weight),
                pdf: s.pdf,
                pdf_is_density: i32::from(s.pdf_is_density),
                transmission: i32::from(s.lobe.contains(BsdfFlags::TRANSMISSION)),
                bounces: s.bounces,
                eta: s.eta,
            };
            // SAFETY: not null, writable by contract.
            unsafe { *out = sample };
            MB_OK
        }
        None => MB_NO_SAMPLE,
    }
}

/// Whether the BSDF's eval and sample are stochastic (1) or deterministic (0): a
/// stochastic one wants a fresh stream per call and, as pbrt-v4's `LayeredBxDF` does, a
/// seed derived from the pair of directions when it must be repeatable.
///
/// # Safety
/// `bsdf` must be null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn mb_bsdf_is_stochastic(bsdf: *const MbBsdf) -> i32 {
    // SAFETY: null or live by contract.
    unsafe { bsdf.as_ref() }.map_or(0, |b| i32::from(b.bsdf.flags().contains(BsdfFlags::STOCHASTIC)))
}

/// The library version, a static NUL-terminated string.
#[unsafe(no_mangle)]
pub extern "C" fn mb_version() -> *const c_char {
    concat!(env!("CARGO_PKG_VERSION"), "\0").as_ptr().cast()
}

#[cfg(test)]
mod tests {
    use super::*;
    use multibounce::models::{ModelKind, build};
    use multibounce::{Distribution, Fresnel, Microfacet, Params};
    use std::ffi::CString;

    fn new(model: &str, fresnel: &str, alpha: f32) -> Result<*mut MbBsdf, String> {
        let (m, d, f) = (CString::new(model).unwrap(), CString::new("ggx").unwrap(), CString::new(fresnel).unwrap());
        let mut out = std::ptr::null_mut();
        let mut err = vec![0 as c_char; 256];
        let code = unsafe {
            mb_bsdf_new(m.as_ptr(), d.as_ptr(), alpha, alpha, f.as_ptr(), 10, &mut out, err.as_mut_ptr(), 256)
        };
        if code == MB_OK {
            Ok(out)
        } else {
            Err(unsafe { CStr::from_ptr(err.as_ptr()) }.to_string_lossy().into_owned())
        }
    }

    /// Values through the C API equal the library's for the same stream numbering.
    #[test]
    fn the_c_api_gives_the_librarys_values() {
        let b = new("cui2023", "Au", 0.5).unwrap();
        let (wi, wo) = (multibounce::direction_deg(30.0, 0.0), multibounce::direction_deg(50.0, 170.0));
        let lib = {
            let mf = Microfacet::isotropic(Distribution::Ggx, 0.5).unwrap();
            build(ModelKind::Cui2023, Params::new(mf, Fresnel::preset("Au").unwrap()), Options::default()).unwrap()
        };
        let c = unsafe { mb_bsdf_eval(b, mb_vec3(wi), mb_vec3(wo), MB_RADIANCE, 7, 3) };
        let r = lib.eval(wi, wo, &mut stream(7, 3));
        assert_eq!(vec3(c), r.as_vec3());
        assert_eq!(unsafe { mb_bsdf_pdf(b, mb_vec3(wi), mb_vec3(wo)) }, lib.pdf(wi, wo));
        let mut s = MbSample::default();
        assert_eq!(unsafe { mb_bsdf_sample(b, mb_vec3(wi), 0.3, 0.6, 0.2, MB_RADIANCE, 7, 4, &mut s) }, MB_OK);
        let r = lib.sample(wi, SampleValues { uc: 0.3, u: [0.6, 0.2] }, &mut stream(7, 4)).unwrap();
        assert_eq!((vec3(s.wo), vec3(s.weight), s.pdf), (r.wo, r.weight.as_vec3(), r.pdf));
        assert_eq!(unsafe { mb_bsdf_is_stochastic(b) }, 1);
        unsafe { mb_bsdf_free(b) };
    }

    /// Bad input gives an error code and a message naming the value, never a crash.
    #[test]
    fn bad_input_gives_codes_and_messages() {
        assert!(new("cook", "one", 0.5).unwrap_err().contains("cook"));
        assert!(new("single", "one", 0.0).unwrap_err().contains("alpha"));
        // Exactly the registry's (model, Fresnel kind) pairs, refused with its message.
        for kind in ModelKind::ALL {
            unsafe { mb_bsdf_free(new(kind.name(), "Au", 0.5).unwrap()) };
            match new(kind.name(), "dielectric:1.5", 0.5) {
                Ok(b) => {
                    assert!(kind.info().dielectric(), "{kind}");
                    unsafe { mb_bsdf_free(b) };
                }
                Err(e) => {
                    assert!(!kind.info().dielectric(), "{kind}: {e}");
                    assert_eq!(e, multibounce::ParamError::NoDielectric { model: kind.name() }.to_string());
                }
            }
        }
        let b = new("single", "dielectric:1.5", 0.5).unwrap();
        let nan = MbVec3 { x: f32::NAN, y: 0.0, z: 1.0 };
        let mut s = MbSample::default();
        assert_eq!(unsafe { mb_bsdf_sample(b, nan, 0.5, 0.5, 0.5, MB_RADIANCE, 1, 1, &mut s) }, MB_INVALID_ARGUMENT);
        let up = MbVec3 { x: 0.0, y: 0.0, z: 1.0 };
        assert_eq!(unsafe { mb_bsdf_sample(b, up, 1.5, 0.5, 0.5, MB_RADIANCE, 1, 1, &mut s) }, MB_INVALID_ARGUMENT);
        assert_eq!(
            unsafe { mb_bsdf_sample(b, up, 0.5, 0.5, 0.5, MB_RADIANCE, 1, 1, std::ptr::null_mut()) },
            MB_NULL_POINTER
        );
        assert_eq!(unsafe { mb_bsdf_eval(std::ptr::null(), up, up, MB_RADIANCE, 1, 1) }, MbVec3::default());
        assert_eq!(unsafe { mb_bsdf_eval(b, nan, up, MB_RADIANCE, 1, 1) }, MbVec3::default());
        unsafe { mb_bsdf_free(b) };
        unsafe { mb_bsdf_free(std::ptr::null_mut()) };
    }

    /// The committed header is what cbindgen makes of this crate today.
    #[test]
    fn the_committed_header_is_current() {
        let dir = env!("CARGO_MANIFEST_DIR");
        let config = cbindgen::Config::from_file(format!("{dir}/cbindgen.toml")).unwrap();
        let mut generated = Vec::new();
        cbindgen::Builder::new().with_crate(dir).with_config(config).generate().unwrap().write(&mut generated);
        let committed = std::fs::read(format!("{dir}/include/multibounce.h")).unwrap_or_default();
        if committed != generated {
            if std::env::var_os("MULTIBOUNCE_WRITE_HEADER").is_some() {
                std::fs::write(format!("{dir}/include/multibounce.h"), &generated).unwrap();
            }
            panic!(
                "include/multibounce.h is stale: rerun with MULTIBOUNCE_WRITE_HEADER=1 cargo test -p multibounce-capi"
            );
        }
    }
}
