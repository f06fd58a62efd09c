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

use multibounce::models::{Model, ModelKind, Options};
use multibounce::sampling::stream;
use multibounce::{Bsdf, BsdfFlags, Fresnel, Microfacet, Params, Rgb, SampleValues, TransportMode};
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
    /// The density for multiple importance sampling. For a stochastic walk it may be 0
    /// where the walk still goes (a dielectric walk's MIS pdf is single scattering's): a
    /// renderer that drops samples of pdf 0 must keep these (docs/C_API.md, "In pbrt-v4").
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

/// The most channels (wavelengths) one [`MbShading`] carries.
pub const MB_MAX_CHANNELS: u32 = 8;

/// Values that vary over a surface or per sample, given to the `_at` calls: a textured
/// roughness, and per-channel conductor Fresnel (the wavelengths of a spectral renderer).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MbShading {
    /// The roughness here, in [1e-4, 4]; 0 keeps the handle's (both must be 0 to keep it).
    pub alpha_x: f32,
    pub alpha_y: f32,
    /// 0: the handle's Fresnel, three (RGB) values out; 1..=`MB_MAX_CHANNELS`: a conductor
    /// of complex index `eta[c] + i k[c]` in channel `c`, `channels` values out. One
    /// microfacet path serves every channel (only Fresnel depends on the wavelength); the
    /// walk runs once per three channels with the same stream, so the channels of one call
    /// are one path's.
    pub channels: u32,
    pub eta: [f32; 8],
    pub k: [f32; 8],
}

/// An immutable BSDF.
pub struct MbBsdf {
    bsdf: Box<dyn Bsdf>,
    kind: ModelKind,
    params: Params,
    options: Options,
    /// Whether the model is cheap to rebuild per call (no tables behind an `Arc`).
    per_point: bool,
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

/// The options string of [`mb_bsdf_new_with`]: comma-separated `name` or `name=value`.
fn parse_options(text: &str) -> Result<Options, String> {
    let mut options = Options::default();
    for item in text.split(',').map(str::trim).filter(|i| !i.is_empty()) {
        let (name, value) = item.split_once('=').map_or((item, None), |(n, v)| (n.trim(), Some(v.trim())));
        let e = |e: multibounce::ParamError| e.to_string();
        match (name, value) {
            ("uncorrelated", None | Some("true" | "1")) => options.uncorrelated = true,
            ("uncorrelated", Some("false" | "0")) => options.uncorrelated = false,
            ("pbrt-masking", None | Some("true" | "1")) => options.pbrt_masking = true,
            ("pbrt-masking", Some("false" | "0")) => options.pbrt_masking = false,
            ("estimator", Some(v)) => options.estimator = Some(v.parse().map_err(e)?),
            ("mis-pdf", Some(v)) => options.mis_pdf = Some(v.parse().map_err(e)?),
            ("sampler", Some(v)) => options.sampler = Some(v.parse().map_err(e)?),
            _ => {
                return Err(format!(
                    "options: cannot read '{item}': expected uncorrelated[=true|false], pbrt-masking[=true|false], estimator=NAME, mis-pdf=NAME or sampler=NAME, separated by commas"
                ));
            }
        }
    }
    Ok(options)
}

fn make(
    model: &str,
    distribution: &str,
    (alpha_x, alpha_y): (f32, f32),
    fresnel: &str,
    max_bounces: u32,
    options: &str,
) -> Result<MbBsdf, String> {
    let e = |e: multibounce::ParamError| e.to_string();
    let kind: ModelKind = model.parse().map_err(e)?;
    let mf = Microfacet::new(distribution.parse().map_err(e)?, alpha_x, alpha_y).map_err(e)?;
    let params = Params::new(mf, fresnel.parse().map_err(e)?).with_max_bounces(max_bounces).map_err(e)?;
    let options = parse_options(options)?;
    let model = Model::new(kind, params, options).map_err(e)?;
    let per_point = !model.is_shared();
    Ok(MbBsdf { bsdf: model.boxed(), kind, params, options, per_point })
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
    // SAFETY: the same contract.
    unsafe {
        mb_bsdf_new_with(
            model,
            distribution,
            alpha_x,
            alpha_y,
            fresnel,
            max_bounces,
            std::ptr::null(),
            out,
            err,
            err_len,
        )
    }
}

/// [`mb_bsdf_new`] with the model's options: `options` null or a comma-separated list of
/// `uncorrelated` (G1 G1 masking for `single`, Mitsuba's `roughconductor`),
/// `pbrt-masking` (`single`'s rough transmission masked as pbrt-v4's dielectric),
/// `estimator=mis|pt|bdpt`, `mis-pdf=h-function|lambert`, `sampler=walk|paper`, as the
/// command line's flags name them; an option the model does not take is an error.
///
/// # Safety
/// As [`mb_bsdf_new`]; `options` null or NUL-terminated.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn mb_bsdf_new_with(
    model: *const c_char,
    distribution: *const c_char,
    alpha_x: f32,
    alpha_y: f32,
    fresnel: *const c_char,
    max_bounces: u32,
    options: *const c_char,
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
    // SAFETY: null or NUL-terminated by contract.
    let options = if options.is_null() { Ok("") } else { unsafe { text(options, "options") } };
    let result = match (args, options) {
        ((Ok(m), Ok(d), Ok(f)), Ok(o)) => make(m, d, (alpha_x, alpha_y), f, max_bounces, o),
        ((Err(e), ..) | (_, Err(e), _) | (.., Err(e)), _) | (_, Err(e)) => {
            // SAFETY: forwarded from the caller.
            unsafe { write_error(err, err_len, &e) };
            return MB_NULL_POINTER;
        }
    };
    match result {
        Ok(b) => {
            // SAFETY: `out` is not null and writable by contract.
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
    let mut weight = [0.0f32; 3];
    // SAFETY: the same contract; the plain record keeps the handle's values.
    unsafe {
        mb_bsdf_sample_at(bsdf, &MbShading::default(), wi, uc, u0, u1, mode_, seed, stream_, out, weight.as_mut_ptr())
    }
}

/// The handle's parameters with the roughness of `shading` (checked once per call), or
/// `MB_INVALID_ARGUMENT`.
fn params_at(b: &MbBsdf, shading: &MbShading) -> Result<Params, i32> {
    let mut params = b.params;
    if shading.alpha_x != 0.0 || shading.alpha_y != 0.0 {
        let d = params.microfacet.distribution();
        params.microfacet = Microfacet::new(d, shading.alpha_x, shading.alpha_y).map_err(|_| MB_INVALID_ARGUMENT)?;
    }
    Ok(params)
}

/// The model of chunk `chunk` (three channels) of `shading`: `params` with that chunk's
/// conductor Fresnel (the handle's with `channels` 0), or `MB_INVALID_ARGUMENT`.
fn chunk_model(b: &MbBsdf, mut params: Params, shading: &MbShading, chunk: usize) -> Result<Model, i32> {
    if shading.channels > 0 {
        if matches!(params.fresnel, Fresnel::Dielectric { .. }) {
            return Err(MB_INVALID_ARGUMENT); // per-channel conductor Fresnel on a dielectric
        }
        let n = shading.channels as usize;
        let at = |v: &[f32; 8], i: usize| v[(3 * chunk + i).min(n - 1)];
        let rgb = |v: &[f32; 8]| Rgb::new(at(v, 0), at(v, 1), at(v, 2));
        params.fresnel = Fresnel::conductor(rgb(&shading.eta), rgb(&shading.k)).map_err(|_| MB_INVALID_ARGUMENT)?;
    }
    Model::new(b.kind, params, b.options).map_err(|_| MB_INVALID_ARGUMENT)
}

/// Calls `call(chunk, model, stream)` for each chunk of three channels of `shading`, every
/// chunk from the same stream `(seed, stream)` (so that all retrace one path); the plain
/// record calls the handle itself. `Err` with the code of a value the handle refuses.
fn for_each_chunk(
    b: &MbBsdf,
    shading: &MbShading,
    (seed, stream_): (u64, u64),
    mut call: impl FnMut(usize, &dyn Bsdf, &mut multibounce::sampling::Stream),
) -> Result<(), i32> {
    if is_plain(shading) {
        call(0, &*b.bsdf, &mut stream(seed, stream_));
        return Ok(());
    }
    let params = params_at(b, shading)?;
    for chunk in 0..chunks(shading).0 {
        let model = chunk_model(b, params, shading, chunk)?;
        call(chunk, &model, &mut stream(seed, stream_));
    }
    Ok(())
}

/// The chunks of three channels of `shading`, and the values written.
fn chunks(shading: &MbShading) -> (usize, usize) {
    match shading.channels as usize {
        0 => (1, 3),
        n => (n.div_ceil(3), n),
    }
}

/// Whether `shading` asks for nothing the handle does not already hold.
fn is_plain(shading: &MbShading) -> bool {
    shading.channels == 0 && shading.alpha_x == 0.0 && shading.alpha_y == 0.0
}

/// Checks what every `_at` call checks: a live handle, a readable shading record that this
/// handle can take.
///
/// # Safety
/// `bsdf`, `shading` null or valid.
unsafe fn at_args<'a>(bsdf: *const MbBsdf, shading: *const MbShading) -> Result<(&'a MbBsdf, MbShading), i32> {
    // SAFETY: null or live by contract.
    let (Some(b), Some(s)) = (unsafe { bsdf.as_ref() }, unsafe { shading.as_ref() }) else {
        return Err(MB_NULL_POINTER);
    };
    if s.channels > MB_MAX_CHANNELS || (!b.per_point && !is_plain(s)) {
        return Err(MB_INVALID_ARGUMENT);
    }
    Ok((b, *s))
}

/// Whether the handle takes per-call values in [`MbShading`] (1), or only the plain record
/// (0: `kulla-conty`, `turquin`, `tabulated` and the dielectric `cui2023` hold tables
/// built for one roughness and one Fresnel at creation).
///
/// # Safety
/// `bsdf` must be null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn mb_bsdf_takes_shading(bsdf: *const MbBsdf) -> i32 {
    // SAFETY: null or live by contract.
    unsafe { bsdf.as_ref() }.map_or(0, |b| i32::from(b.per_point))
}

/// `f(wi, wo)` (without the cosine) and the MIS pdf with the values of `shading`: writes
/// `shading.channels` values (3 when it is 0) into `f` and the pdf into `*pdf` (when not
/// null). Invalid directions give zeros and `MB_OK`, as [`mb_bsdf_eval`]; a roughness or
/// index out of range, or per-point values the handle does not take
/// ([`mb_bsdf_takes_shading`]), give `MB_INVALID_ARGUMENT` and zeros.
///
/// # Safety
/// `bsdf` and `shading` null or valid; `f` must point to `max(channels, 3)` writable floats;
/// `pdf` null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn mb_bsdf_eval_at(
    bsdf: *const MbBsdf,
    shading: *const MbShading,
    wi: MbVec3,
    wo: MbVec3,
    mode_: i32,
    seed: u64,
    stream_: u64,
    f: *mut f32,
    pdf: *mut f32,
) -> i32 {
    if f.is_null() {
        return MB_NULL_POINTER;
    }
    // SAFETY: forwarded from the caller.
    let (b, s) = match unsafe { at_args(bsdf, shading) } {
        Ok(x) => x,
        Err(code) => return code,
    };
    let mut values = [0.0f32; 9];
    let mut density = 0.0;
    let (wi, wo) = (vec3(wi), vec3(wo));
    let result = for_each_chunk(b, &s, (seed, stream_), |chunk, m, rng| {
        let (v, p) = m.eval_pdf_with(wi, wo, mode(mode_), rng);
        values[3 * chunk..3 * chunk + 3].copy_from_slice(&v.to_array());
        density = p;
    });
    let code = match result {
        Ok(()) => MB_OK,
        Err(code) => {
            (values, density) = ([0.0; 9], 0.0);
            code
        }
    };
    let n_out = chunks(&s).1;
    // SAFETY: `f` holds `n_out` floats and `pdf` is null or writable, by contract.
    unsafe {
        std::ptr::copy_nonoverlapping(values.as_ptr(), f, n_out);
        if !pdf.is_null() {
            *pdf = density;
        }
    }
    code
}

/// The MIS density of `wo` given `wi` at the roughness of `shading` (its Fresnel is not
/// needed); 0 for invalid input.
///
/// # Safety
/// `bsdf` and `shading` must be null or valid.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn mb_bsdf_pdf_at(bsdf: *const MbBsdf, shading: *const MbShading, wi: MbVec3, wo: MbVec3) -> f32 {
    // SAFETY: forwarded from the caller.
    let Ok((b, s)) = (unsafe { at_args(bsdf, shading) }) else { return 0.0 };
    let mut pdf = 0.0;
    let rough = MbShading { channels: 0, ..s };
    let _ = for_each_chunk(b, &rough, (0, 0), |_, m, _| pdf = m.pdf(vec3(wi), vec3(wo)));
    pdf
}

/// [`mb_bsdf_sample`] with the values of `shading`: fills `*out` (its `weight` the first
/// three channels) and writes `shading.channels` weights (3 when it is 0) into `weight`.
/// Every channel's weight is the same sampled path's. Returns as [`mb_bsdf_sample`], or
/// `MB_INVALID_ARGUMENT` for values the handle does not take.
///
/// # Safety
/// `bsdf` and `shading` null or valid; `out` null or writable; `weight` must point to
/// `max(channels, 3)` writable floats.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn mb_bsdf_sample_at(
    bsdf: *const MbBsdf,
    shading: *const MbShading,
    wi: MbVec3,
    uc: f32,
    u0: f32,
    u1: f32,
    mode_: i32,
    seed: u64,
    stream_: u64,
    out: *mut MbSample,
    weight: *mut f32,
) -> i32 {
    if out.is_null() || weight.is_null() {
        return MB_NULL_POINTER;
    }
    // SAFETY: forwarded from the caller.
    let (b, s) = match unsafe { at_args(bsdf, shading) } {
        Ok(x) => x,
        Err(code) => return code,
    };
    let u = SampleValues { uc, u: [u0, u1] };
    let w = vec3(wi);
    if !u.is_valid() || !multibounce::bsdf::usable(w) {
        return MB_INVALID_ARGUMENT;
    }
    let mut weights = [0.0f32; 9];
    let (mut first, mut missed) = (None, false);
    let result = for_each_chunk(b, &s, (seed, stream_), |chunk, m, rng| match m.sample_with(w, u, mode(mode_), rng) {
        Some(sampled) => {
            // Fresnel never steers a conductor's walk: every chunk retraces the first path.
            debug_assert!(first.is_none_or(|f: multibounce::BsdfSample| f.wo == sampled.wo));
            weights[3 * chunk..3 * chunk + 3].copy_from_slice(&sampled.weight.to_array());
            first.get_or_insert(sampled);
        }
        None => missed = true,
    });
    if let Err(code) = result {
        return code;
    }
    if missed {
        return MB_NO_SAMPLE;
    }
    let n_out = chunks(&s).1;
    let Some(s) = first else { return MB_NO_SAMPLE };
    let sample = MbSample {
        wo: mb_vec3(s.wo),
        weight: MbVec3 { x: weights[0], y: weights[1], z: weights[2] },
        pdf: s.pdf,
        pdf_is_density: i32::from(s.pdf_is_density),
        transmission: i32::from(s.lobe.contains(BsdfFlags::TRANSMISSION)),
        bounces: s.bounces,
        eta: s.eta,
    };
    // SAFETY: not null and writable, `weight` holds `n_out` floats, by contract.
    unsafe {
        *out = sample;
        std::ptr::copy_nonoverlapping(weights.as_ptr(), weight, n_out);
    }
    MB_OK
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

    fn new_with(model: &str, fresnel: &str, alpha: (f32, f32), options: &str) -> Result<*mut MbBsdf, String> {
        let (m, d, f, o) = (
            CString::new(model).unwrap(),
            CString::new("beckmann").unwrap(),
            CString::new(fresnel).unwrap(),
            CString::new(options).unwrap(),
        );
        let mut out = std::ptr::null_mut();
        let mut err = vec![0 as c_char; 256];
        let code = unsafe {
            mb_bsdf_new_with(
                m.as_ptr(),
                d.as_ptr(),
                alpha.0,
                alpha.1,
                f.as_ptr(),
                10,
                o.as_ptr(),
                &mut out,
                err.as_mut_ptr(),
                256,
            )
        };
        if code == MB_OK {
            Ok(out)
        } else {
            Err(unsafe { CStr::from_ptr(err.as_ptr()) }.to_string_lossy().into_owned())
        }
    }

    fn eval_at(b: *const MbBsdf, s: &MbShading, wi: glam::Vec3, wo: glam::Vec3, seed: u64) -> (Vec<f32>, f32, i32) {
        let mut f = [0.0f32; 9];
        let mut pdf = -1.0;
        let code =
            unsafe { mb_bsdf_eval_at(b, s, mb_vec3(wi), mb_vec3(wo), MB_RADIANCE, seed, 2, f.as_mut_ptr(), &mut pdf) };
        (f[..s.channels.max(3) as usize].to_vec(), pdf, code)
    }

    fn sample_at(b: *const MbBsdf, s: &MbShading, wi: glam::Vec3, seed: u64) -> (MbSample, Vec<f32>, i32) {
        let mut out = MbSample::default();
        let mut w = [0.0f32; 9];
        let code = unsafe {
            mb_bsdf_sample_at(b, s, mb_vec3(wi), 0.4, 0.3, 0.8, MB_RADIANCE, seed, 5, &mut out, w.as_mut_ptr())
        };
        (out, w[..s.channels.max(3) as usize].to_vec(), code)
    }

    fn shading(alpha: (f32, f32), eta: &[f32], k: &[f32]) -> MbShading {
        let mut s = MbShading { alpha_x: alpha.0, alpha_y: alpha.1, channels: eta.len() as u32, ..Default::default() };
        s.eta[..eta.len()].copy_from_slice(eta);
        s.k[..k.len()].copy_from_slice(k);
        s
    }

    /// Per-call roughness and per-channel Fresnel give exactly what a handle made with
    /// those values gives, for every channel of a four-wavelength call (the fourth from a
    /// second run of the same path), in eval, pdf and sample.
    #[test]
    fn per_call_values_equal_a_handle_made_with_them() {
        let (wi, wo) = (multibounce::direction_deg(40.0, 0.0), multibounce::direction_deg(60.0, 150.0));
        let (eta, k) = ([0.2f32, 0.5, 1.3, 1.6], [3.5f32, 2.4, 1.9, 1.7]);
        for model in ["cui2023", "heitz2016", "single", "bitterli2022", "wang2022"] {
            let base = new_with(model, "one", (0.3, 0.3), "").unwrap();
            let s = shading((0.6, 0.4), &eta, &k);
            let (f, pdf, code) = eval_at(base, &s, wi, wo, 11);
            let (sampled, weight, scode) = sample_at(base, &s, wi, 11);
            assert_eq!((code, scode), (MB_OK, MB_OK), "{model}");
            let rgb = new_with(model, "conductor:0.2,0.5,1.3:3.5,2.4,1.9", (0.6, 0.4), "").unwrap();
            let fourth = new_with(model, "conductor:1.6,1.6,1.6:1.7,1.7,1.7", (0.6, 0.4), "").unwrap();
            let plain = MbShading::default();
            let (f3, pdf3, _) = eval_at(rgb, &plain, wi, wo, 11);
            let (f4, ..) = eval_at(fourth, &plain, wi, wo, 11);
            assert_eq!((&f[..3], f[3], pdf), (&f3[..], f4[0], pdf3), "{model}");
            assert!(f.iter().all(|v| *v > 0.0), "{model}: {f:?}");
            let (s3, w3, _) = sample_at(rgb, &plain, wi, 11);
            let (s4, w4, _) = sample_at(fourth, &plain, wi, 11);
            assert_eq!((sampled.wo, sampled.pdf, &weight[..3]), (s3.wo, s3.pdf, &w3[..]), "{model}");
            assert_eq!((s4.wo, weight[3]), (s3.wo, w4[0]), "{model}");
            let p = unsafe { mb_bsdf_pdf_at(base, &s, mb_vec3(wi), mb_vec3(wo)) };
            assert_eq!(p, pdf3, "{model}");
            for b in [base, rgb, fourth] {
                unsafe { mb_bsdf_free(b) };
            }
        }
    }

    /// Options reach the model (uncorrelated masking is what a handle of the library with
    /// it gives, and differs from the default); bad ones are refused by name.
    #[test]
    fn options_reach_the_model_and_bad_ones_are_named() {
        let (wi, wo) = (multibounce::direction_deg(70.0, 0.0), multibounce::direction_deg(75.0, 180.0));
        let plain = MbShading::default();
        let un = new_with("single", "Au", (0.5, 0.5), "uncorrelated").unwrap();
        let co = new_with("single", "Au", (0.5, 0.5), "").unwrap();
        let lib = {
            let mf = Microfacet::isotropic(Distribution::Beckmann, 0.5).unwrap();
            let o = Options { uncorrelated: true, ..Options::default() };
            build(ModelKind::Single, Params::new(mf, Fresnel::preset("Au").unwrap()), o).unwrap()
        };
        let (fu, ..) = eval_at(un, &plain, wi, wo, 1);
        let (fc, ..) = eval_at(co, &plain, wi, wo, 1);
        assert_eq!(fu, lib.eval(wi, wo, &mut stream(1, 2)).to_array().to_vec());
        assert!(fu[0] < fc[0] * 0.99, "{fu:?} {fc:?}");
        assert!(new_with("cui2023", "Au", (0.5, 0.5), "uncorrelated").unwrap_err().contains("uncorrelated"));
        assert!(new_with("cui2023", "Au", (0.5, 0.5), "colour=red").unwrap_err().contains("colour=red"));
        assert!(new_with("cui2023", "Au", (0.5, 0.5), "estimator=fast").unwrap_err().contains("fast"));
        let ok = new_with("cui2023", "Au", (0.5, 0.5), " estimator=pt, mis-pdf=lambert ").unwrap();
        for b in [un, co, ok] {
            unsafe { mb_bsdf_free(b) };
        }
    }

    /// What a handle cannot take per call is refused with a code and zeros, never a panic.
    #[test]
    fn per_call_values_a_handle_cannot_take_are_refused() {
        let (wi, wo) = (multibounce::direction_deg(30.0, 0.0), multibounce::direction_deg(30.0, 180.0));
        let tab = new_with("tabulated", "Au", (0.5, 0.5), "").unwrap();
        assert_eq!(unsafe { mb_bsdf_takes_shading(tab) }, 0);
        let (f, pdf, code) = eval_at(tab, &shading((0.7, 0.7), &[], &[]), wi, wo, 1);
        assert_eq!((f, pdf, code), (vec![0.0; 3], -1.0, MB_INVALID_ARGUMENT));
        let (_, _, code) = eval_at(tab, &MbShading::default(), wi, wo, 1);
        assert_eq!(code, MB_OK);
        let glass = new_with("single", "dielectric:1.5", (0.5, 0.5), "").unwrap();
        assert_eq!(unsafe { mb_bsdf_takes_shading(glass) }, 1);
        let (f, _, code) = eval_at(glass, &shading((0.0, 0.0), &[1.0], &[1.0]), wi, wo, 1);
        assert_eq!((f, code), (vec![0.0; 3], MB_INVALID_ARGUMENT));
        let cu = new_with("cui2023", "one", (0.5, 0.5), "").unwrap();
        for bad in [shading((0.0, 0.5), &[], &[]), shading((0.5, 0.5), &[-1.0], &[1.0]), shading((9.0, 9.0), &[], &[])]
        {
            assert_eq!(eval_at(cu, &bad, wi, wo, 1).2, MB_INVALID_ARGUMENT, "{bad:?}");
            assert_eq!(sample_at(cu, &bad, wi, 1).2, MB_INVALID_ARGUMENT, "{bad:?}");
        }
        let too_many = MbShading { channels: MB_MAX_CHANNELS + 1, ..Default::default() };
        assert_eq!(sample_at(cu, &too_many, wi, 1).2, MB_INVALID_ARGUMENT);
        let mut f = [0.0f32; 3];
        let null = unsafe {
            mb_bsdf_eval_at(
                cu,
                std::ptr::null(),
                mb_vec3(wi),
                mb_vec3(wo),
                0,
                1,
                1,
                f.as_mut_ptr(),
                std::ptr::null_mut(),
            )
        };
        assert_eq!(null, MB_NULL_POINTER);
        for b in [tab, glass, cu] {
            unsafe { mb_bsdf_free(b) };
        }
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
