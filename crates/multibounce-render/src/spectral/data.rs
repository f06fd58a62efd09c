//! Spectral data, parsed once from the text files under `data/spectra/` (facts carried over
//! from pbrt-v4's sources, one `wavelength value...` row per line, `#` comments): the CIE
//! 1931 2-degree observer at 1 nm, the same observer and D65 at 5 nm (what the RGB fit
//! integrates), and pbrt-v4's named spectra (measured metals' `eta` and `k`, Schott
//! glasses, CIE illuminants).

use std::sync::LazyLock;

/// The rows of a data file: its numbers, line by line (comments and blank lines skipped;
/// the files are this crate's own, and the tests check every row's length and order).
fn rows(text: &str) -> Vec<Vec<f64>> {
    text.lines()
        .map(|l| l.split('#').next().unwrap_or(""))
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.split_whitespace().filter_map(|v| v.parse::<f64>().ok()).collect())
        .collect()
}

/// `[wavelength, x, y, z]`, 360 to 830 nm in 1 nm steps.
pub static CIE_1NM: LazyLock<Vec<[f64; 4]>> = LazyLock::new(|| {
    rows(include_str!("../../data/spectra/cie_1931_2deg.txt"))
        .iter()
        .filter(|r| r.len() >= 4)
        .map(|r| [r[0], r[1], r[2], r[3]])
        .collect()
});

/// `[x, y, z]`, 360 to 830 nm in 5 nm steps.
pub static CIE_5NM: LazyLock<Vec<[f64; 3]>> =
    LazyLock::new(|| rows(include_str!("../../data/spectra/cie_5nm.txt")).iter().map(|r| [r[1], r[2], r[3]]).collect());

/// D65, 360 to 830 nm in 5 nm steps (relative).
pub static D65_5NM: LazyLock<Vec<f64>> = LazyLock::new(|| {
    rows(include_str!("../../data/spectra/cie_d65_5nm.txt")).iter().filter(|r| r.len() >= 2).map(|r| r[1]).collect()
});

/// The named spectra: name and file text.
pub const NAMED: &[(&str, &str)] = &[
    ("glass-BAF10", include_str!("../../data/spectra/named/glass-BAF10.txt")),
    ("glass-BK7", include_str!("../../data/spectra/named/glass-BK7.txt")),
    ("glass-F10", include_str!("../../data/spectra/named/glass-F10.txt")),
    ("glass-F11", include_str!("../../data/spectra/named/glass-F11.txt")),
    ("glass-F5", include_str!("../../data/spectra/named/glass-F5.txt")),
    ("glass-FK51A", include_str!("../../data/spectra/named/glass-FK51A.txt")),
    ("glass-LASF9", include_str!("../../data/spectra/named/glass-LASF9.txt")),
    ("illum-acesD60", include_str!("../../data/spectra/named/illum-acesD60.txt")),
    ("metal-Ag-eta", include_str!("../../data/spectra/named/metal-Ag-eta.txt")),
    ("metal-Ag-k", include_str!("../../data/spectra/named/metal-Ag-k.txt")),
    ("metal-Al-eta", include_str!("../../data/spectra/named/metal-Al-eta.txt")),
    ("metal-Al-k", include_str!("../../data/spectra/named/metal-Al-k.txt")),
    ("metal-Au-eta", include_str!("../../data/spectra/named/metal-Au-eta.txt")),
    ("metal-Au-k", include_str!("../../data/spectra/named/metal-Au-k.txt")),
    ("metal-Cu-eta", include_str!("../../data/spectra/named/metal-Cu-eta.txt")),
    ("metal-Cu-k", include_str!("../../data/spectra/named/metal-Cu-k.txt")),
    ("metal-CuZn-eta", include_str!("../../data/spectra/named/metal-CuZn-eta.txt")),
    ("metal-CuZn-k", include_str!("../../data/spectra/named/metal-CuZn-k.txt")),
    ("metal-MgO-eta", include_str!("../../data/spectra/named/metal-MgO-eta.txt")),
    ("metal-MgO-k", include_str!("../../data/spectra/named/metal-MgO-k.txt")),
    ("metal-TiO2-eta", include_str!("../../data/spectra/named/metal-TiO2-eta.txt")),
    ("metal-TiO2-k", include_str!("../../data/spectra/named/metal-TiO2-k.txt")),
    ("stdillum-A", include_str!("../../data/spectra/named/stdillum-A.txt")),
    ("stdillum-D50", include_str!("../../data/spectra/named/stdillum-D50.txt")),
    ("stdillum-D65", include_str!("../../data/spectra/named/stdillum-D65.txt")),
    ("stdillum-F1", include_str!("../../data/spectra/named/stdillum-F1.txt")),
    ("stdillum-F10", include_str!("../../data/spectra/named/stdillum-F10.txt")),
    ("stdillum-F11", include_str!("../../data/spectra/named/stdillum-F11.txt")),
    ("stdillum-F12", include_str!("../../data/spectra/named/stdillum-F12.txt")),
    ("stdillum-F2", include_str!("../../data/spectra/named/stdillum-F2.txt")),
    ("stdillum-F3", include_str!("../../data/spectra/named/stdillum-F3.txt")),
    ("stdillum-F4", include_str!("../../data/spectra/named/stdillum-F4.txt")),
    ("stdillum-F5", include_str!("../../data/spectra/named/stdillum-F5.txt")),
    ("stdillum-F6", include_str!("../../data/spectra/named/stdillum-F6.txt")),
    ("stdillum-F7", include_str!("../../data/spectra/named/stdillum-F7.txt")),
    ("stdillum-F8", include_str!("../../data/spectra/named/stdillum-F8.txt")),
    ("stdillum-F9", include_str!("../../data/spectra/named/stdillum-F9.txt")),
];

/// The wavelength-value pairs of the named spectrum `name`.
#[must_use]
pub fn named_pairs(name: &str) -> Option<Vec<(f32, f32)>> {
    let (_, text) = NAMED.iter().find(|(n, _)| *n == name)?;
    Some(rows(text).iter().filter(|r| r.len() >= 2).map(|r| (r[0] as f32, r[1] as f32)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The tables have the lengths and ranges the code assumes, and every named file parses
    /// into ascending wavelengths.
    #[test]
    fn the_tables_have_their_shapes() {
        assert_eq!(CIE_1NM.len(), 471);
        assert_eq!(CIE_1NM[0][0], 360.0);
        assert_eq!(CIE_1NM[470][0], 830.0);
        assert_eq!(CIE_5NM.len(), 95);
        assert!(rows(include_str!("../../data/spectra/cie_1931_2deg.txt")).iter().all(|r| r.len() == 4));
        assert_eq!(D65_5NM.len(), 95);
        // pbrt-v4's CIE_Y_integral: the observer's y summed at 1 nm.
        let y: f64 = CIE_1NM.iter().map(|r| r[2]).sum();
        assert!((y - 106.856_895).abs() < 1e-3, "{y}");
        for (name, _) in NAMED {
            let p = named_pairs(name).unwrap();
            assert!(p.len() > 10 && p.windows(2).all(|w| w[1].0 > w[0].0), "{name}");
            let (_, text) = NAMED.iter().find(|(n, _)| n == name).unwrap();
            assert!(rows(text).iter().all(|r| r.len() == 2), "{name}: a row without two numbers");
        }
    }
}
