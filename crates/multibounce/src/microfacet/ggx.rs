//! GGX (Trowbridge-Reitz): D, Lambda and visible-normal sampling by the spherical cap
//! (Dupuy and Benyoub 2023), which stays valid for views below the horizon.

use glam::Vec3;

/// `D(m) = 1 / (pi ax ay (x^2/ax^2 + y^2/ay^2 + z^2)^2)` at `m = h / |h|`, from `h` and
/// `hh = h.h` (`hh = 1` for a normalised `m`): multiplied through by `(ax ay)^4`, the sum
/// is `t(m) = x^2 ay^2 + y^2 ax^2 + z^2 ax^2 ay^2 = t(h) / hh`, so
/// `D = (ax ay hh / t(h))^2 ax ay / pi`: one division, grouped so that a short `h`
/// underflows nothing.
#[inline]
pub(super) fn d_half(h: Vec3, hh: f32, ax: f32, ay: f32) -> f32 {
    let axy = ax * ay;
    let t = (h.x * ay) * (h.x * ay) + (h.y * ax) * (h.y * ax) + (h.z * axy) * (h.z * axy);
    let r = axy * hh / t;
    r * r * (axy * std::f32::consts::FRAC_1_PI)
}

/// Unsigned Lambda from `r2 = ax^2 x^2 + ay^2 y^2` and `z = |w.z|`:
/// `(-1 + sqrt(1 + r2/z^2)) / 2 = (s - z) / (2 z)` with `s = sqrt(r2 + z^2)`, written as
/// `r2 / (2 z (s + z))` (`s - z = r2 / (s + z)`) to avoid the cancellation near normal
/// incidence: one square root and one division.
#[inline]
pub(super) fn lambda(r2: f32, z: f32) -> f32 {
    if z == 0.0 {
        return f32::INFINITY;
    }
    let s = (r2 + z * z).sqrt();
    r2 / (2.0 * z * (s + z))
}

/// Visible normal for the view `w` (either hemisphere). In the stretched configuration the
/// visible normals of a view `v` are `normalize(v + c)` with `c` uniform on the unit sphere
/// restricted to `c.z > -v.z` (the cap above the plane where `v + c` stays upward).
///
/// In f32: with `z = 1 - u2 (1 + v.z)` the normal's height is written as
/// `z + v.z = (1 + v.z)(1 - u2)` and the cap radius as `sqrt(u2 w (2 - u2 w))`,
/// `w = 1 + v.z`, so that neither cancels for views near the horizon or straight down;
/// `1 + v.z` itself is `(v.x^2 + v.y^2) / (1 - v.z)` for downward views.
#[inline]
pub(super) fn sample_visible(w: Vec3, ax: f32, ay: f32, u1: f32, u2: f32) -> Vec3 {
    let v = Vec3::new(ax * w.x, ay * w.y, w.z).normalize();
    let (sin_p, cos_p) = crate::sampling::sin_cos_turns(u1);
    let r2 = v.x * v.x + v.y * v.y;
    let one_plus_vz = if v.z >= 0.0 { 1.0 + v.z } else { r2 / (1.0 - v.z) };
    let t = u2 * one_plus_vz;
    let s = (t * (2.0 - t)).max(0.0).sqrt();
    let h = Vec3::new(s * cos_p + v.x, s * sin_p + v.y, one_plus_vz * (1.0 - u2));
    let m = Vec3::new(ax * h.x, ay * h.y, h.z.max(0.0));
    let n2 = m.length_squared();
    if !(n2 > 0.0) || !n2.is_finite() {
        return Vec3::Z;
    }
    let m = m * n2.sqrt().recip();
    if m.z > 0.0 { m } else { Vec3::new(m.x, m.y, f32::MIN_POSITIVE).normalize() }
}
