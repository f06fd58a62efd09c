//! Spectral rendering, as pbrt-v4 renders: each camera sample carries radiance at a few
//! sampled wavelengths, every colour of the scene is a spectrum evaluated there, and the
//! film turns the samples into CIE XYZ and then linear sRGB.
//!
//! - [`Wavelengths`]: [`CHANNELS`] wavelengths per camera sample, stratified from one
//!   uniform and importance-sampled by pbrt-v4's visible-wavelength density. They ride in
//!   the three channels of [`Rgb`]: every BSDF already carries three channels along one
//!   microfacet path, and only Fresnel and albedos depend on the wavelength, so the
//!   multiple-bounce models take three wavelengths for the price of one.
//! - [`Spectrum`]: what a scene colour is spectrally: an RGB value lifted to a smooth
//!   reflectance ([`rgb2spec`], Jakob and Hanika 2019), unbounded (`eta`, `k`: scaled) or
//!   an illuminant (times the colour space's white, D65), a named or tabulated spectrum at
//!   full resolution (linear between its samples), a blackbody, a constant.
//! - [`Film`]: a sample's XYZ is the average over its wavelengths of the observer times
//!   radiance over the density (pbrt-v4's `cie1931` sensor), scaled by the imaging ratio
//!   (ISO / 100), then linear sRGB.
//!
//! pbrt-v4 carries four wavelengths per sample, this renderer three: the estimates have the
//! same mean (each wavelength is one stratum of the same density), with a little more
//! colour noise per sample.

pub mod data;
pub mod rgb2spec;
pub mod scene;

use multibounce::Rgb;
pub use rgb2spec::{RgbToSpectrum, Sigmoid};
use std::sync::Arc;

/// Wavelengths per camera sample (pbrt-v4: 4).
pub const CHANNELS: usize = 3;

/// The visible range (nm).
pub const LAMBDA_MIN: f32 = 360.0;
pub const LAMBDA_MAX: f32 = 830.0;

/// pbrt-v4's visible-wavelength density, `0.0039398042 / cosh^2(0.0072 (l - 538))` on
/// [`LAMBDA_MIN`, `LAMBDA_MAX`] (an approximation of the luminous efficiency's shape).
#[must_use]
#[inline]
pub fn visible_pdf(l: f32) -> f32 {
    if !(LAMBDA_MIN..=LAMBDA_MAX).contains(&l) {
        return 0.0;
    }
    // 1 / cosh^2 x = 4 / (e^x + e^-x)^2, one exponential.
    let e = (0.0072 * (l - 538.0)).exp();
    let s = e + 1.0 / e;
    4.0 * 0.003_939_804 / (s * s)
}

/// The inverse of that density's distribution: `538 - 138.888889 atanh(0.85691062 -
/// 1.82750197 u)`.
#[must_use]
#[inline]
pub fn sample_visible(u: f32) -> f32 {
    538.0 - 138.888_89 * (0.856_910_6 - 1.827_502 * u).atanh()
}

/// The wavelengths of one camera sample and their densities.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Wavelengths {
    pub lambda: [f32; CHANNELS],
    /// Density of each (0 for a wavelength a dispersive surface terminated).
    pub pdf: [f32; CHANNELS],
}

impl Wavelengths {
    /// [`CHANNELS`] wavelengths from one uniform `u`, at `u + i / CHANNELS` (mod 1).
    #[must_use]
    pub fn sample_visible(u: f32) -> Self {
        let lambda = std::array::from_fn(|i| {
            let mut v = u + i as f32 / CHANNELS as f32;
            if v >= 1.0 {
                v -= 1.0;
            }
            sample_visible(v).clamp(LAMBDA_MIN, LAMBDA_MAX)
        });
        Self { lambda, pdf: lambda.map(visible_pdf) }
    }

    /// Keeps only the first wavelength (pbrt-v4's `TerminateSecondary`, where a dispersive
    /// surface sends each wavelength its own way): the others get density 0 and the first
    /// stands for all of them.
    pub fn terminate_secondary(&mut self) {
        if self.pdf[1] == 0.0 && self.pdf[2] == 0.0 {
            return;
        }
        self.pdf = [self.pdf[0] / CHANNELS as f32, 0.0, 0.0];
    }
}

/// A spectrum linear between samples (ascending wavelengths), zero outside them (as
/// pbrt-v4's `PiecewiseLinearSpectrum`), held as its values at every nm of the visible
/// range (linear between those: a path vertex reads it in constant time, where a search
/// over the samples made spectral renders of `benches/speed/spheres.pbrt` 1.7x slower).
#[derive(Clone, Debug, PartialEq)]
pub struct Piecewise {
    /// At `LAMBDA_MIN + i` nm.
    dense: Vec<f32>,
}

impl Piecewise {
    /// From wavelength-value pairs; `None` unless there are two or more, finite, with
    /// ascending wavelengths.
    #[must_use]
    pub fn new(pairs: &[(f32, f32)]) -> Option<Self> {
        if pairs.len() < 2
            || pairs.iter().any(|(l, v)| !l.is_finite() || !v.is_finite())
            || pairs.windows(2).any(|w| w[1].0 <= w[0].0)
        {
            return None;
        }
        let n = pairs.len();
        let at = |l: f32| -> f32 {
            if !(l >= pairs[0].0 && l <= pairs[n - 1].0) {
                return 0.0;
            }
            let i = pairs.partition_point(|p| p.0 <= l).clamp(1, n - 1);
            let ((l0, v0), (l1, v1)) = (pairs[i - 1], pairs[i]);
            v0 + (l - l0) / (l1 - l0) * (v1 - v0)
        };
        let steps = (LAMBDA_MAX - LAMBDA_MIN) as usize;
        Some(Self { dense: (0..=steps).map(|i| at(LAMBDA_MIN + i as f32)).collect() })
    }

    /// Its value at `l` (nm): 0 outside the visible range.
    #[must_use]
    #[inline]
    pub fn eval(&self, l: f32) -> f32 {
        let x = l - LAMBDA_MIN;
        if !(x >= 0.0 && x <= (self.dense.len() - 1) as f32) {
            return 0.0;
        }
        let i = (x as usize).min(self.dense.len() - 2);
        let t = x - i as f32;
        self.dense[i] + t * (self.dense[i + 1] - self.dense[i])
    }

    /// The spectrum scaled by `s`.
    #[must_use]
    pub fn scaled(mut self, s: f32) -> Self {
        self.dense.iter_mut().for_each(|v| *v *= s);
        self
    }
}

/// Planck's law (W sr^-1 m^-3) at `l` nm and `kelvin`.
#[must_use]
pub fn planck(l: f32, kelvin: f32) -> f32 {
    if kelvin <= 0.0 {
        return 0.0;
    }
    const C: f64 = 299_792_458.0;
    const H: f64 = 6.626_069_57e-34;
    const KB: f64 = 1.380_648_8e-23;
    let m = f64::from(l) * 1e-9;
    (2.0 * H * C * C / (m.powi(5) * ((H * C / (m * KB * f64::from(kelvin))).exp() - 1.0))) as f32
}

/// A colour as a spectrum.
#[derive(Clone, Debug, PartialEq)]
pub enum Spectrum {
    Constant(f32),
    /// A lifted RGB reflectance (values in `[0, 1]`): the sigmoid itself.
    Albedo(Sigmoid),
    /// A lifted unbounded RGB value: `scale` times a sigmoid (pbrt-v4: twice the largest
    /// channel times the sigmoid of the value over that).
    Unbounded {
        scale: f32,
        sigmoid: Sigmoid,
    },
    /// A lifted RGB illuminant: an unbounded lift times the white (D65 of luminance 1 on
    /// film).
    Illuminant {
        scale: f32,
        sigmoid: Sigmoid,
        white: Arc<Piecewise>,
    },
    /// A tabulated spectrum (named, from a file, inline pairs).
    Piecewise(Arc<Piecewise>),
    /// A blackbody at `kelvin`, times `scale`.
    Blackbody {
        kelvin: f32,
        scale: f32,
    },
}

impl Spectrum {
    /// Its values at the wavelengths `wl`, in the three channels.
    #[must_use]
    #[inline]
    pub fn sample(&self, wl: &Wavelengths) -> Rgb {
        let [a, b, c] = wl.lambda.map(|l| self.eval(l));
        Rgb::new(a, b, c)
    }

    /// Its value at `l` nm.
    #[must_use]
    pub fn eval(&self, l: f32) -> f32 {
        match self {
            Self::Constant(v) => *v,
            Self::Albedo(s) => s.eval(l),
            Self::Unbounded { scale, sigmoid } => scale * sigmoid.eval(l),
            Self::Illuminant { scale, sigmoid, white } => scale * sigmoid.eval(l) * white.eval(l),
            Self::Piecewise(p) => p.eval(l),
            Self::Blackbody { kelvin, scale } => scale * planck(l, *kelvin),
        }
    }

    /// Its luminance as radiance on film: the observer's `y` times it, summed at 1 nm
    /// (pbrt-v4's `SpectrumToPhotometric`; 1 for the white of an RGB illuminant (1, 1, 1)).
    #[must_use]
    pub fn luminance(&self) -> f64 {
        data::CIE_1NM.iter().map(|r| r[2] * f64::from(self.eval(r[0] as f32))).sum::<f64>()
    }

    /// This spectrum scaled to luminance 1 (as pbrt-v4 divides every light's spectrum by
    /// its `SpectrumToPhotometric` before its `scale`); unchanged if it has none.
    #[must_use]
    pub fn normalised(self) -> Self {
        let y = self.luminance();
        if !(y > 0.0 && y.is_finite()) {
            return self;
        }
        self.times(1.0 / y as f32)
    }

    /// This spectrum times `s`.
    #[must_use]
    pub fn times(self, s: f32) -> Self {
        match self {
            Self::Constant(v) => Self::Constant(v * s),
            Self::Albedo(sigmoid) => Self::Unbounded { scale: s, sigmoid },
            Self::Unbounded { scale, sigmoid } => Self::Unbounded { scale: scale * s, sigmoid },
            Self::Illuminant { scale, sigmoid, white } => Self::Illuminant { scale: scale * s, sigmoid, white },
            Self::Piecewise(p) => Self::Piecewise(Arc::new(Arc::unwrap_or_clone(p).scaled(s))),
            Self::Blackbody { kelvin, scale } => Self::Blackbody { kelvin, scale: scale * s },
        }
    }
}

/// The observer's `y` summed at 1 nm from 360 to 830 nm (pbrt-v4's `CIE_Y_integral`).
#[must_use]
pub fn cie_y_integral() -> f64 {
    data::CIE_1NM.iter().map(|r| r[2]).sum()
}

/// pbrt-v4's named spectrum `name` (`metal-Au-eta`, `glass-BK7`, `stdillum-D65`, ...);
/// illuminants (`stdillum-*`, `illum-*`) scaled as pbrt-v4 registers them (`y` times the
/// spectrum summing to the observer's own sum).
#[must_use]
pub fn named(name: &str) -> Option<Spectrum> {
    // Held at its end values out to the visible range's ends, as pbrt-v4 extends them.
    let mut pairs = data::named_pairs(name)?;
    if pairs.first().is_some_and(|p| p.0 > LAMBDA_MIN) {
        pairs.insert(0, (LAMBDA_MIN - 1.0, pairs[0].1));
    }
    if let Some(&(l, v)) = pairs.last()
        && l < LAMBDA_MAX
    {
        pairs.push((LAMBDA_MAX + 1.0, v));
    }
    let p = Piecewise::new(&pairs)?;
    let s = Spectrum::Piecewise(Arc::new(p));
    Some(if name.starts_with("stdillum-") || name.starts_with("illum-") {
        s.normalised().times(cie_y_integral() as f32)
    } else {
        s
    })
}

/// How RGB values become spectra: the sRGB table and the white of illuminants.
#[derive(Clone, Debug)]
pub struct Lift {
    pub(crate) table: Arc<RgbToSpectrum>,
    white: Arc<Piecewise>,
}

impl Lift {
    /// With the sRGB table, solved on first use in the process (about a second on two
    /// cores) and shared after: an immutable value, the same in every run.
    #[must_use]
    pub fn srgb() -> Self {
        static SRGB: std::sync::OnceLock<Arc<RgbToSpectrum>> = std::sync::OnceLock::new();
        Self::with_table(SRGB.get_or_init(|| Arc::new(RgbToSpectrum::srgb())).clone())
    }

    /// With a table already solved.
    #[must_use]
    pub fn with_table(table: Arc<RgbToSpectrum>) -> Self {
        let Some(Spectrum::Piecewise(white)) = named("stdillum-D65").map(Spectrum::normalised) else {
            unreachable!("D65 is in the data");
        };
        Self { table, white }
    }

    /// A reflectance (pbrt-v4's `RGBAlbedoSpectrum`; channels clamped to `[0, 1]`).
    #[must_use]
    pub fn albedo(&self, rgb: Rgb) -> Spectrum {
        Spectrum::Albedo(self.table.lookup(rgb.to_array()))
    }

    /// An unbounded value (pbrt-v4's `RGBUnboundedSpectrum`: `eta`, `k`, scaled colours).
    #[must_use]
    pub fn unbounded(&self, rgb: Rgb) -> Spectrum {
        let (scale, sigmoid) = self.scaled(rgb);
        Spectrum::Unbounded { scale, sigmoid }
    }

    /// An illuminant (pbrt-v4's `RGBIlluminantSpectrum`): of luminance equal to the RGB's,
    /// white at (1, 1, 1).
    #[must_use]
    pub fn illuminant(&self, rgb: Rgb) -> Spectrum {
        let (scale, sigmoid) = self.scaled(rgb);
        Spectrum::Illuminant { scale, sigmoid, white: self.white.clone() }
    }

    /// An illuminant's values at `wl` without building the spectrum (texels of an
    /// environment map).
    #[must_use]
    #[inline]
    pub fn illuminant_at(&self, rgb: Rgb, wl: &Wavelengths) -> Rgb {
        let (scale, sigmoid) = self.scaled(rgb);
        let [a, b, c] = wl.lambda.map(|l| scale * sigmoid.eval(l) * self.white.eval(l));
        Rgb::new(a, b, c)
    }

    /// A reflectance's values at `wl` (texels of a texture).
    #[must_use]
    #[inline]
    pub fn albedo_at(&self, rgb: Rgb, wl: &Wavelengths) -> Rgb {
        let s = self.table.lookup(rgb.to_array());
        let [a, b, c] = wl.lambda.map(|l| s.eval(l));
        Rgb::new(a, b, c)
    }

    /// `2 max(rgb)` and the sigmoid of `rgb` over it (the grey 0 for black).
    fn scaled(&self, rgb: Rgb) -> (f32, Sigmoid) {
        let m = rgb.max_element().max(0.0);
        if !(m > 0.0 && m.is_finite()) {
            return (0.0, Sigmoid::grey(0.0));
        }
        let scale = 2.0 * m;
        (scale, self.table.lookup((rgb / scale).to_array()))
    }
}

/// The film's conversion of a sample's spectral radiance to linear sRGB.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Film {
    /// pbrt-v4's imaging ratio: exposure time times ISO / 100 (1 by default).
    pub imaging_ratio: f32,
}

impl Default for Film {
    fn default() -> Self {
        Self { imaging_ratio: 1.0 }
    }
}

impl Film {
    /// Linear sRGB of the radiance `l` carried at `wl`: XYZ is the average over the
    /// wavelengths of the 1 nm observer (its nearest sample, as pbrt-v4 reads it) times
    /// radiance over density.
    #[must_use]
    #[inline]
    pub fn to_rgb(&self, l: Rgb, wl: &Wavelengths) -> Rgb {
        let cie = &*data::CIE_1NM;
        let mut xyz = [0.0f32; 3];
        for (i, v) in l.to_array().iter().enumerate() {
            let pdf = wl.pdf[i];
            if pdf <= 0.0 {
                continue;
            }
            let k = ((wl.lambda[i] - LAMBDA_MIN).round() as usize).min(cie.len() - 1);
            let w = v / pdf;
            for (c, x) in xyz.iter_mut().enumerate() {
                *x += cie[k][c + 1] as f32 * w;
            }
        }
        let s = self.imaging_ratio / CHANNELS as f32;
        let m = &rgb2spec::XYZ_TO_SRGB;
        let row = |r: usize| (m[r][0] as f32 * xyz[0] + m[r][1] as f32 * xyz[1] + m[r][2] as f32 * xyz[2]) * s;
        Rgb::new(row(0), row(1), row(2))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use multibounce::sampling::{stream, uniform};

    /// The wavelength sampler's inverse and density agree: the density integrates to 1 and
    /// the sampled wavelengths' histogram follows it.
    #[test]
    fn visible_sampling_follows_its_density() {
        let total: f64 = (0..4700).map(|i| f64::from(visible_pdf(360.05 + i as f32 * 0.1)) * 0.1).sum();
        assert!((total - 1.0).abs() < 2e-3, "{total}");
        let mut rng = stream(3, 4);
        let n = 200_000;
        let mut bins = [0u32; 10];
        for _ in 0..n {
            let l = sample_visible(uniform(&mut rng));
            assert!((LAMBDA_MIN - 0.1..=LAMBDA_MAX + 0.1).contains(&l));
            bins[(((l - 360.0) / 47.0) as usize).min(9)] += 1;
        }
        for (b, &count) in bins.iter().enumerate() {
            let expected: f64 =
                (0..470).map(|i| f64::from(visible_pdf(360.0 + b as f32 * 47.0 + (i as f32 + 0.5) * 0.1)) * 0.1).sum();
            let p = expected;
            let sigma = (p * (1.0 - p) / n as f64).sqrt();
            let got = f64::from(count) / n as f64;
            assert!((got - p).abs() < 5.0 * sigma + 1e-4, "bin {b}: {got} vs {p}");
        }
    }

    /// The film gives a white illuminant's RGB back (Monte Carlo over wavelengths, within
    /// five standard errors), and a blackbody of luminance 1 has luminance 1 on film.
    #[test]
    fn film_gives_white_back() {
        let lift = Lift::srgb();
        let film = Film::default();
        for (spectrum, want) in [
            (lift.illuminant(Rgb::ONE), Some(Rgb::ONE)),
            (lift.illuminant(Rgb::new(0.3, 0.6, 0.9)), Some(Rgb::new(0.3, 0.6, 0.9))),
            (Spectrum::Blackbody { kelvin: 3000.0, scale: 1.0 }.normalised(), None),
        ] {
            let mut rng = stream(9, 1);
            let n = 100_000;
            let (mut s, mut s2) = ([0.0f64; 3], [0.0f64; 3]);
            let mut lum = (0.0f64, 0.0f64);
            for _ in 0..n {
                let wl = Wavelengths::sample_visible(uniform(&mut rng));
                let c = film.to_rgb(spectrum.sample(&wl), &wl);
                for k in 0..3 {
                    s[k] += f64::from(c[k]);
                    s2[k] += f64::from(c[k]).powi(2);
                }
                let y = f64::from(crate::integrator::luminance(c));
                lum = (lum.0 + y, lum.1 + y * y);
            }
            let stat = |s: f64, s2: f64| {
                let m = s / n as f64;
                (m, ((s2 / n as f64 - m * m) / n as f64).sqrt())
            };
            match want {
                Some(w) => {
                    for k in 0..3 {
                        let (m, se) = stat(s[k], s2[k]);
                        // The sRGB matrix's white is D65 to four digits: a 2e-3 floor.
                        assert!((m - f64::from(w[k])).abs() < 5.0 * se + 3e-3, "channel {k}: {m} +- {se} vs {}", w[k]);
                    }
                }
                None => {
                    let (m, se) = stat(lum.0, lum.1);
                    assert!((m - 1.0).abs() < 5.0 * se + 3e-3, "luminance {m} +- {se}");
                }
            }
        }
    }

    /// Terminating the secondary wavelengths keeps the estimate's mean: the first
    /// wavelength alone, at a third of its density, averages to the same XYZ.
    #[test]
    fn terminated_wavelengths_keep_the_mean() {
        let lift = Lift::srgb();
        let film = Film::default();
        let spectrum = lift.illuminant(Rgb::new(0.8, 0.4, 0.1));
        let mut rng = stream(5, 6);
        let n = 200_000;
        // The difference of the two estimates per sample: its mean is 0 within five
        // standard errors.
        let (mut d, mut d2) = ([0.0f64; 3], [0.0f64; 3]);
        for _ in 0..n {
            let mut wl = Wavelengths::sample_visible(uniform(&mut rng));
            let full = film.to_rgb(spectrum.sample(&wl), &wl);
            wl.terminate_secondary();
            let one = film.to_rgb(spectrum.sample(&wl), &wl);
            for k in 0..3 {
                let x = f64::from(one[k] - full[k]);
                d[k] += x;
                d2[k] += x * x;
            }
        }
        for k in 0..3 {
            let m = d[k] / n as f64;
            let se = ((d2[k] / n as f64 - m * m) / n as f64).sqrt();
            assert!(se > 0.0 && m.abs() < 5.0 * se + 1e-4, "channel {k}: {m} +- {se}");
        }
    }
}
