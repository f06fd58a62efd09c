//! Pixel reconstruction filters, pbrt-v4's `box`, `gaussian`, `triangle` and `mitchell`
//! with its parameters and defaults, applied by filter importance sampling: each camera
//! sample is placed at an offset drawn from the filter itself (pbrt-v4's `Filter::Sample`),
//! so the pixel is the plain mean of its samples and no sample is shared between pixels.
//!
//! Every filter here is separable, `f(x, y) = f_x(x) f_y(y)`. Box and triangle are sampled
//! exactly (weight 1). Gaussian and Mitchell are sampled from a 256-bin table of each
//! axis's `|f|` (bins aligned with Mitchell's knots, masses by Simpson's rule, exact for
//! Mitchell's cubics), uniform within a bin, and the sample carries the weight
//! `f(x) / (p(x) * integral(f))`: its mean is exactly 1 over the table, so the image's mean
//! is unchanged; for the Gaussian it stays within a few percent of 1 except in the last
//! bins of the tail, and Mitchell's negative lobes give negative weights, as in pbrt-v4.

use glam::Vec2;

/// Bins of each tabulated axis (a multiple of 4: Mitchell's knots at `|x| = r/2` fall on
/// bin edges).
const BINS: usize = 256;

/// The filters pbrt-v4 files name, with their parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FilterKind {
    /// Uniform over `[-r, r]^2` (pbrt-v4's default radius 0.5: one pixel).
    Box { radius: Vec2 },
    /// `max(0, g(x) - g(r))` per axis, `g` the normal density of `sigma` (pbrt-v4: radius 1.5,
    /// sigma 0.5; its default filter).
    Gaussian { radius: Vec2, sigma: f32 },
    /// `max(0, r - |x|)` per axis (pbrt-v4: radius 2).
    Triangle { radius: Vec2 },
    /// Mitchell-Netravali with `b`, `c` on `2x/r` per axis (pbrt-v4: radius 2, b = c = 1/3).
    Mitchell { radius: Vec2, b: f32, c: f32 },
}

impl FilterKind {
    /// Accepted names.
    pub const NAMES: &'static str = "box, gaussian, triangle, mitchell";

    /// The filter `name` with pbrt-v4's default parameters.
    pub fn with_defaults(name: &str) -> Result<Self, String> {
        Ok(match name {
            "box" => Self::Box { radius: Vec2::splat(0.5) },
            "gaussian" => Self::Gaussian { radius: Vec2::splat(1.5), sigma: 0.5 },
            "triangle" => Self::Triangle { radius: Vec2::splat(2.0) },
            "mitchell" => Self::Mitchell { radius: Vec2::splat(2.0), b: 1.0 / 3.0, c: 1.0 / 3.0 },
            other => return Err(format!("unknown pixel filter '{other}': expected one of {}", Self::NAMES)),
        })
    }

    /// The name pbrt-v4 gives it.
    #[must_use]
    pub fn name(&self) -> &'static str {
        match self {
            Self::Box { .. } => "box",
            Self::Gaussian { .. } => "gaussian",
            Self::Triangle { .. } => "triangle",
            Self::Mitchell { .. } => "mitchell",
        }
    }

    /// The half-widths in pixels.
    #[must_use]
    pub fn radius(&self) -> Vec2 {
        match *self {
            Self::Box { radius } | Self::Gaussian { radius, .. } | Self::Triangle { radius } => radius,
            Self::Mitchell { radius, .. } => radius,
        }
    }

    /// The same filter with other half-widths.
    #[must_use]
    pub fn with_radius(mut self, r: Vec2) -> Self {
        match &mut self {
            Self::Box { radius } | Self::Gaussian { radius, .. } | Self::Triangle { radius } => *radius = r,
            Self::Mitchell { radius, .. } => *radius = r,
        }
        self
    }

    /// One axis of the filter (`axis` 0 is x), unnormalised, at offset `x` in pixels.
    #[must_use]
    pub fn eval_axis(&self, axis: usize, x: f32) -> f32 {
        let r = self.radius()[axis];
        if x.abs() > r {
            return 0.0;
        }
        match *self {
            Self::Box { .. } => 1.0,
            Self::Gaussian { sigma, .. } => (gaussian(x, sigma) - gaussian(r, sigma)).max(0.0),
            Self::Triangle { .. } => (r - x.abs()).max(0.0),
            Self::Mitchell { b, c, .. } => mitchell_1d(2.0 * x / r, b, c),
        }
    }

    /// The filter at offset `p`, unnormalised (pbrt-v4's `Filter::Evaluate`).
    #[must_use]
    pub fn eval(&self, p: Vec2) -> f32 {
        self.eval_axis(0, p.x) * self.eval_axis(1, p.y)
    }
}

/// The normal density of `sigma` at `x`.
fn gaussian(x: f32, sigma: f32) -> f32 {
    (-x * x / (2.0 * sigma * sigma)).exp() / ((2.0 * std::f32::consts::PI).sqrt() * sigma)
}

/// Mitchell and Netravali's cubic on `[-2, 2]`.
fn mitchell_1d(x: f32, b: f32, c: f32) -> f32 {
    let x = x.abs();
    let v = if x <= 1.0 {
        (12.0 - 9.0 * b - 6.0 * c) * x * x * x + (-18.0 + 12.0 * b + 6.0 * c) * x * x + (6.0 - 2.0 * b)
    } else if x <= 2.0 {
        (-b - 6.0 * c) * x * x * x + (6.0 * b + 30.0 * c) * x * x + (-12.0 * b - 48.0 * c) * x + (8.0 * b + 24.0 * c)
    } else {
        0.0
    };
    v / 6.0
}

/// How one axis is sampled.
#[derive(Clone, Debug, PartialEq)]
enum Axis {
    Uniform(f32),
    Tent(f32),
    /// Cumulative masses of `|f|` over `BINS` equal bins of `[-r, r]`, and the ratio of
    /// the total mass of `|f|` to the signed integral of `f`.
    Table {
        r: f32,
        cdf: Vec<f64>,
        abs_over_signed: f64,
    },
}

/// A validated filter ready to sample.
#[derive(Clone, Debug, PartialEq)]
pub struct Filter {
    kind: FilterKind,
    axes: [Axis; 2],
}

impl Default for Filter {
    /// The one-pixel box filter (what every image was before filters existed).
    fn default() -> Self {
        Self::new(FilterKind::Box { radius: Vec2::splat(0.5) }).unwrap_or_else(|_| unreachable!())
    }
}

impl Filter {
    /// Checks the parameters (radii in `(0, 16]`, sigma positive, Mitchell's `b`, `c`
    /// finite, a positive integral) and builds the sampling tables.
    pub fn new(kind: FilterKind) -> Result<Self, String> {
        let r = kind.radius();
        if !(r.x > 0.0 && r.y > 0.0 && r.x <= 16.0 && r.y <= 16.0) {
            return Err(format!("{} filter radius {} x {}: expected pixels in (0, 16]", kind.name(), r.x, r.y));
        }
        match kind {
            FilterKind::Gaussian { sigma, .. } if !(sigma > 0.0 && sigma <= 16.0) => {
                return Err(format!("gaussian filter sigma {sigma}: expected pixels in (0, 16]"));
            }
            FilterKind::Mitchell { b, c, .. }
                if !(b.is_finite() && c.is_finite() && b.abs() <= 4.0 && c.abs() <= 4.0) =>
            {
                return Err(format!("mitchell filter B {b}, C {c}: expected numbers in [-4, 4]"));
            }
            _ => {}
        }
        let axis = |a: usize| -> Result<Axis, String> {
            Ok(match kind {
                FilterKind::Box { .. } => Axis::Uniform(r[a]),
                FilterKind::Triangle { .. } => Axis::Tent(r[a]),
                _ => table(&kind, a)?,
            })
        };
        Ok(Self { kind, axes: [axis(0)?, axis(1)?] })
    }

    /// The filter and its parameters.
    #[must_use]
    pub fn kind(&self) -> FilterKind {
        self.kind
    }

    /// An offset from the pixel centre for the uniforms `u`, and its weight (1 for box and
    /// triangle; near 1, mean exactly 1, for the tabulated filters).
    #[must_use]
    #[inline]
    pub fn sample(&self, u: [f32; 2]) -> (Vec2, f32) {
        let (x, wx) = self.sample_axis(0, u[0]);
        let (y, wy) = self.sample_axis(1, u[1]);
        (Vec2::new(x, y), wx * wy)
    }

    fn sample_axis(&self, a: usize, u: f32) -> (f32, f32) {
        match &self.axes[a] {
            Axis::Uniform(r) => (r * (2.0 * u - 1.0), 1.0),
            Axis::Tent(r) => {
                let x = if u < 0.5 { (2.0 * u).sqrt() - 1.0 } else { 1.0 - (2.0 * (1.0 - u)).sqrt() };
                (r * x, 1.0)
            }
            Axis::Table { r, cdf, abs_over_signed } => {
                let total = cdf[BINS];
                let target = f64::from(u) * total;
                // The last bin edge at or below the target.
                let i = cdf.partition_point(|c| *c <= target).saturating_sub(1).min(BINS - 1);
                let mass = cdf[i + 1] - cdf[i];
                let t = if mass > 0.0 { ((target - cdf[i]) / mass).clamp(0.0, 1.0) } else { 0.5 };
                let h = 2.0 * f64::from(*r) / BINS as f64;
                let x = -f64::from(*r) + (i as f64 + t) * h;
                // p(x) = mass / (h * total) and the signed integral is total / abs_over_signed,
                // so f(x) / (p(x) * integral) = f(x) * h * abs_over_signed / mass.
                let f = f64::from(self.kind.eval_axis(a, x as f32));
                let w = if mass > 0.0 { f * h / mass * abs_over_signed } else { 0.0 };
                (x as f32, w as f32)
            }
        }
    }
}

/// The table of one axis of a Gaussian or Mitchell filter.
fn table(kind: &FilterKind, a: usize) -> Result<Axis, String> {
    let r = kind.radius()[a];
    let h = 2.0 * f64::from(r) / BINS as f64;
    let mut cdf = Vec::with_capacity(BINS + 1);
    cdf.push(0.0);
    let mut signed = 0.0;
    for i in 0..BINS {
        // Simpson's rule on 8 sub-intervals: exact for the Mitchell cubic within a bin.
        let x0 = -f64::from(r) + i as f64 * h;
        let n = 8;
        let mut s = 0.0;
        for k in 0..=n {
            let wk = if k == 0 || k == n {
                1.0
            } else if k % 2 == 1 {
                4.0
            } else {
                2.0
            };
            s += wk * f64::from(kind.eval_axis(a, (x0 + h * k as f64 / n as f64) as f32));
        }
        let integral = s * h / (3.0 * n as f64);
        signed += integral;
        let last = cdf[i];
        cdf.push(last + integral.abs());
    }
    if !(signed > 0.0 && cdf[BINS] > 0.0) {
        return Err(format!("{} filter: its integral is not positive", kind.name()));
    }
    Ok(Axis::Table { r, abs_over_signed: cdf[BINS] / signed, cdf })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn all() -> Vec<Filter> {
        ["box", "gaussian", "triangle", "mitchell"]
            .iter()
            .map(|n| Filter::new(FilterKind::with_defaults(n).unwrap()).unwrap())
            .collect()
    }

    /// Offsets stay within the radius and the mean weight is 1 (the image's mean is kept).
    #[test]
    fn samples_stay_in_the_footprint_with_mean_weight_one() {
        for f in all() {
            let r = f.kind().radius();
            let n = 512 * 400;
            let (mut sum, mut sum_sq) = (0.0f64, 0.0f64);
            for i in 0..n {
                // A stratified grid of uniforms: the mean converges quickly.
                let u = [(i % 512) as f32 / 512.0 + 1e-3, ((i / 512) as f32 + 0.5) / (n / 512) as f32];
                let (p, w) = f.sample(u);
                assert!(p.x.abs() <= r.x + 1e-5 && p.y.abs() <= r.y + 1e-5, "{:?}: {p}", f.kind());
                sum += f64::from(w);
                sum_sq += f64::from(w * w);
            }
            let mean = sum / f64::from(n);
            let sd = (sum_sq / f64::from(n) - mean * mean).max(0.0).sqrt();
            assert!(
                (mean - 1.0).abs() < 5.0 * sd / f64::from(n).sqrt() + 2e-3,
                "{}: mean weight {mean}",
                f.kind().name()
            );
        }
    }

    /// The sampled offsets follow the filter: a histogram of x against the normalised
    /// |f_x| (integrated independently of the sampler's table, by the midpoint rule).
    #[test]
    fn offsets_follow_the_filter() {
        for f in all() {
            let r = f.kind().radius().x;
            let bins = 20;
            let mut hist = vec![0.0f64; bins];
            let n = 400_000u32;
            for i in 0..n {
                let u = [(i as f32 + 0.5) / n as f32, 0.5];
                let (p, _) = f.sample(u);
                let b = (((p.x + r) / (2.0 * r)) * bins as f32) as usize;
                hist[b.min(bins - 1)] += 1.0 / f64::from(n);
            }
            let m = 2000;
            let fine: Vec<f64> = (0..bins * m)
                .map(|k| {
                    let x = -r + 2.0 * r * (k as f32 + 0.5) / (bins * m) as f32;
                    f64::from(f.kind().eval_axis(0, x).abs())
                })
                .collect();
            let total: f64 = fine.iter().sum();
            for (b, h) in hist.iter().enumerate() {
                let expect = fine[b * m..(b + 1) * m].iter().sum::<f64>() / total;
                // Not a Monte Carlo error: the uniforms are a midpoint grid, so the
                // histogram is off by the grid's 1/n at each bin edge and by the table's
                // piecewise-constant density inside a bin (under 1e-3 of a bin's mass here);
                // a wrong sampler (a flat or shifted density) is off by 1e-2 and more.
                assert!((h - expect).abs() < 2e-3, "{} bin {b}: {h} against {expect}", f.kind().name());
            }
        }
    }

    #[test]
    fn bad_parameters_are_refused() {
        assert!(Filter::new(FilterKind::Box { radius: Vec2::new(0.0, 1.0) }).is_err());
        assert!(Filter::new(FilterKind::Gaussian { radius: Vec2::ONE, sigma: f32::NAN }).is_err());
        assert!(Filter::new(FilterKind::Mitchell { radius: Vec2::ONE, b: f32::INFINITY, c: 0.0 }).is_err());
        assert!(FilterKind::with_defaults("lanczos").unwrap_err().contains("box, gaussian"));
    }
}
