//! The shading frame (normal and tangent) and a BSDF placed in it ([`Shaded`]): what a
//! renderer holds at a scattering vertex, with world-space directions.

use crate::bsdf::{Bsdf, BsdfSample, EvalPdfSample, SampleValues, TransportMode};
use crate::sampling::Stream;
use crate::spectrum::Rgb;
use glam::Vec3;

/// An orthonormal frame around a unit normal (Duff et al. 2017, "Building an Orthonormal
/// Basis, Revisited"): the local shading frame, `n` its +z.
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    pub t: Vec3,
    pub b: Vec3,
    pub n: Vec3,
}

impl Frame {
    /// The frame around the unit vector `n`.
    #[must_use]
    pub fn new(n: Vec3) -> Self {
        let sign = 1.0f32.copysign(n.z);
        let a = -1.0 / (sign + n.z);
        let b = n.x * n.y * a;
        Self {
            t: Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
            b: Vec3::new(b, sign + n.y * n.y * a, -n.y),
            n,
        }
    }

    /// The frame with normal `n` and tangent `dpdu` projected into the plane of `n` (its
    /// `t` axis), as pbrt-v4 builds its shading frame (`Frame::FromXZ(dpdu, ns)`: `b = n x
    /// t`), so that anisotropic roughness follows the surface's `u` direction. Where `dpdu`
    /// is (nearly) parallel to `n`, zero or not finite, the frame of [`Frame::new`].
    #[must_use]
    #[inline]
    pub fn from_normal_tangent(n: Vec3, dpdu: Vec3) -> Self {
        let t = dpdu - n * n.dot(dpdu);
        let len2 = t.length_squared();
        if !(len2 > 1e-12 * dpdu.length_squared()) || !len2.is_finite() {
            return Self::new(n);
        }
        let t = t * (1.0 / len2.sqrt());
        Self { t, b: n.cross(t), n }
    }

    /// World to local coordinates.
    #[must_use]
    #[inline]
    pub fn to_local(self, w: Vec3) -> Vec3 {
        Vec3::new(w.dot(self.t), w.dot(self.b), w.dot(self.n))
    }

    /// Local to world coordinates.
    #[must_use]
    #[inline]
    pub fn to_world(self, w: Vec3) -> Vec3 {
        w.x * self.t + w.y * self.b + w.z * self.n
    }
}

/// A BSDF in a shading frame, with the direction light leaves by (`wi`, pointing away from
/// the surface) fixed: pbrt-v4's `BSDF`. Directions given and returned are in world space;
/// the checked [`Bsdf`] does the rest in the frame.
#[derive(Clone, Copy)]
pub struct Shaded<'a> {
    pub bsdf: &'a dyn Bsdf,
    pub frame: Frame,
    /// `wi` in the frame.
    wi: Vec3,
}

impl<'a> Shaded<'a> {
    /// `bsdf` in `frame`, for the world-space direction `wi`.
    #[must_use]
    #[inline]
    pub fn new(bsdf: &'a dyn Bsdf, frame: Frame, wi: Vec3) -> Self {
        Self { bsdf, frame, wi: frame.to_local(wi) }
    }

    /// `wi` in the frame.
    #[must_use]
    #[inline]
    pub fn wi_local(&self) -> Vec3 {
        self.wi
    }

    /// `f(wi, wo)` and the MIS pdf of the world-space `wo`.
    #[inline]
    pub fn eval_pdf(&self, wo: Vec3, mode: TransportMode, rng: &mut Stream) -> (Rgb, f32) {
        self.bsdf.eval_pdf_with(self.wi, self.frame.to_local(wo), mode, rng)
    }

    /// [`Shaded::eval_pdf`] for the world-space `wl` and [`Shaded::sample`] in one call
    /// ([`Bsdf::eval_pdf_sample_with`]: the model shares what it can between them).
    #[inline]
    pub fn eval_pdf_sample(&self, wl: Vec3, u: SampleValues, mode: TransportMode, rng: &mut Stream) -> EvalPdfSample {
        let (fp, s) = self.bsdf.eval_pdf_sample_with(self.wi, self.frame.to_local(wl), u, mode, rng);
        (fp, s.map(|s| self.in_world(s)))
    }

    /// A sampled direction, returned in world space (its weight, pdf and `eta` as the
    /// BSDF gives them).
    #[inline]
    pub fn sample(&self, u: SampleValues, mode: TransportMode, rng: &mut Stream) -> Option<BsdfSample> {
        self.bsdf.sample_with(self.wi, u, mode, rng).map(|s| self.in_world(s))
    }

    /// A sample with its direction in world space.
    #[inline]
    fn in_world(&self, mut s: BsdfSample) -> BsdfSample {
        s.wo = self.frame.to_world(s.wo);
        s
    }
}

#[cfg(test)]
mod frame_tests {
    use super::Frame;
    use glam::Vec3;

    /// Orthonormal and right-handed for normals all over the sphere, including the poles
    /// and the `n.z = -1` branch, and the two transforms inverse to each other.
    #[test]
    fn frames_are_orthonormal_and_invert() {
        let mut normals = vec![Vec3::Z, -Vec3::Z, Vec3::X, Vec3::new(0.0, -1.0, 1e-7).normalize()];
        for i in 0..200 {
            let (t, p) = (i as f32 * 0.0157, i as f32 * 0.731);
            normals.push(Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos()));
        }
        for n in normals {
            let f = Frame::new(n);
            for (a, b) in [(f.t, f.b), (f.b, f.n), (f.n, f.t)] {
                assert!(a.dot(b).abs() < 1e-5, "{n}: not orthogonal");
            }
            for v in [f.t, f.b, f.n] {
                assert!((v.length() - 1.0).abs() < 1e-5, "{n}: not unit");
            }
            assert!(f.t.cross(f.b).dot(f.n) > 0.999, "{n}: not right-handed");
            let w = Vec3::new(0.3, -0.5, 0.81).normalize();
            assert!((f.to_world(f.to_local(w)) - w).length() < 1e-5);
            assert!((f.to_local(n) - Vec3::Z).length() < 1e-5);
            // With a tangent: the same properties, t along the tangent's projection.
            let dpdu = Vec3::new(0.2, 1.0, -0.4);
            let g = Frame::from_normal_tangent(n, dpdu);
            assert!(g.t.dot(g.n).abs() < 1e-5 && g.b.dot(g.n).abs() < 1e-5 && g.t.dot(g.b).abs() < 1e-5);
            assert!(g.t.cross(g.b).dot(g.n) > 0.999, "{n}: not right-handed");
            let proj = dpdu - n * n.dot(dpdu);
            if proj.length() > 1e-3 {
                assert!(g.t.dot(proj.normalize()) > 0.9999, "{n}: t not along dpdu");
            }
        }
        // A tangent along the normal, zero or NaN falls back to the normal-only frame.
        for bad in [Vec3::Z, Vec3::ZERO, Vec3::NAN] {
            let g = Frame::from_normal_tangent(Vec3::Z, bad);
            assert!(g.t.is_finite() && g.t.dot(Vec3::Z).abs() < 1e-6);
        }
    }
}
