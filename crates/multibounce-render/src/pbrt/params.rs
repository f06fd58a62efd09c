//! Parameter lists (`"float radius" [ 1 ]`): parsing, typed access, RGB and named spectra.

use super::lexer::{Tok, Token, describe};
use super::{Ctx, SceneError, State};
use glam::Vec3;
use multibounce::{Fresnel, Rgb};

/// One parameter: type, name, values.
#[derive(Clone, Debug)]
pub(super) struct Param {
    pub(super) ty: String,
    pub(super) name: String,
    pub(super) nums: Vec<f64>,
    pub(super) strs: Vec<String>,
    pub(super) line: usize,
    pub(super) used: std::cell::Cell<bool>,
}

pub(super) struct ParamList(pub(super) Vec<Param>);

impl ParamList {
    pub(super) fn get(&self, name: &str) -> Option<&Param> {
        let p = self.0.iter().find(|p| p.name == name)?;
        p.used.set(true);
        Some(p)
    }
    pub(super) fn float(&self, name: &str, default: f64, e: &Ctx) -> Result<f64, SceneError> {
        match self.get(name) {
            None => Ok(default),
            Some(p) if p.nums.len() == 1 && p.nums[0].is_finite() => Ok(p.nums[0]),
            Some(p) => Err(e.err(p.line, format!("parameter '{name}' needs one finite number"))),
        }
    }
    pub(super) fn int(&self, name: &str, default: i64, e: &Ctx) -> Result<i64, SceneError> {
        let v = self.float(name, default as f64, e)?;
        if v.fract() != 0.0 || v.abs() > 1e9 {
            return Err(e.err(self.line_of(name), format!("parameter '{name}' needs an integer, got {v}")));
        }
        Ok(v as i64)
    }
    pub(super) fn string(&self, name: &str) -> Option<(String, usize)> {
        self.get(name).and_then(|p| p.strs.first().map(|s| (s.clone(), p.line)))
    }
    pub(super) fn bool(&self, name: &str, default: bool) -> bool {
        match self.get(name) {
            Some(p) => p.strs.first().map_or(p.nums.first().is_some_and(|v| *v != 0.0), |s| s == "true"),
            None => default,
        }
    }
    pub(super) fn vec3(&self, name: &str, e: &Ctx) -> Result<Option<Vec3>, SceneError> {
        match self.get(name) {
            None => Ok(None),
            Some(p) if p.nums.len() == 3 && p.nums.iter().all(|v| v.is_finite()) => {
                Ok(Some(Vec3::new(p.nums[0] as f32, p.nums[1] as f32, p.nums[2] as f32)))
            }
            Some(p) => Err(e.err(p.line, format!("parameter '{name}' needs three finite numbers"))),
        }
    }
    pub(super) fn floats(&self, name: &str) -> Option<(&[f64], usize)> {
        self.get(name).map(|p| (p.nums.as_slice(), p.line))
    }
    pub(super) fn line_of(&self, name: &str) -> usize {
        self.0.iter().find(|p| p.name == name).map_or(0, |p| p.line)
    }
    pub(super) fn unused(&self) -> impl Iterator<Item = &Param> {
        self.0.iter().filter(|p| !p.used.get())
    }
}

pub(super) fn takes_type(d: &str) -> bool {
    matches!(
        d,
        "Camera"
            | "Film"
            | "Sampler"
            | "Integrator"
            | "Shape"
            | "Material"
            | "LightSource"
            | "AreaLightSource"
            | "MakeNamedMaterial"
            | "NamedMaterial"
            | "Include"
            | "Import"
            | "PixelFilter"
            | "Accelerator"
            | "ColorSpace"
            | "Texture"
            | "ObjectBegin"
            | "ObjectInstance"
            | "MakeNamedMedium"
            | "MediumInterface"
            | "CoordinateSystem"
            | "CoordSysTransform"
            | "Attribute"
    )
}

pub(super) fn parse_params(toks: &[Token], mut i: usize, ctx: &Ctx) -> Result<(ParamList, usize), SceneError> {
    let mut out = Vec::new();
    while let Some(Token { tok: Tok::Str(decl), line }) = toks.get(i) {
        let mut parts = decl.split_whitespace();
        let (Some(ty), Some(name), None) = (parts.next(), parts.next(), parts.next()) else {
            // A bare string after the parameters (e.g. Texture's class): stop here.
            break;
        };
        let line = *line;
        i += 1;
        let mut nums = Vec::new();
        let mut strs = Vec::new();
        let mut take = |t: &Tok| -> Result<bool, SceneError> {
            match t {
                Tok::Num(v) => nums.push(*v),
                Tok::Str(s) => strs.push(s.clone()),
                Tok::Word(w) if w == "true" || w == "false" => strs.push(w.clone()),
                _ => return Ok(false),
            }
            Ok(true)
        };
        match toks.get(i).map(|t| &t.tok) {
            Some(Tok::Open) => {
                i += 1;
                loop {
                    match toks.get(i) {
                        Some(Token { tok: Tok::Close, .. }) => {
                            i += 1;
                            break;
                        }
                        Some(t) if take(&t.tok)? => i += 1,
                        Some(t) => {
                            let found = format!("{} on line {}", describe(&t.tok), t.line);
                            return Err(ctx.err(line, format!("parameter \"{decl}\": missing ']' (found {found})")));
                        }
                        None => {
                            return Err(ctx.err(line, format!("parameter \"{decl}\": missing ']'")));
                        }
                    }
                }
            }
            Some(t) if take(t)? => i += 1,
            _ => return Err(ctx.err(line, format!("parameter \"{decl}\" has no value"))),
        }
        out.push(Param { ty: ty.into(), name: name.into(), nums, strs, line, used: std::cell::Cell::new(false) });
    }
    Ok((ParamList(out), i))
}

/// Metals pbrt-v4 names by spectrum, as (eta, k) at 650/550/450 nm.
pub(super) fn named_metal(name: &str) -> Option<Fresnel> {
    let metal = name.strip_prefix("metal-")?.rsplit_once('-')?.0;
    match metal {
        "Au" | "Ag" | "Cu" | "Al" => Fresnel::preset(metal).ok(),
        "CuZn" => Fresnel::conductor(Rgb::new(0.44, 0.53, 1.09), Rgb::new(3.70, 2.77, 1.83)).ok(),
        _ => None,
    }
}

pub(super) fn rgb_param(p: &ParamList, name: &str, ctx: &Ctx, st: &mut State) -> Result<Option<Rgb>, SceneError> {
    let Some(param) = p.get(name) else {
        return Ok(None);
    };
    match param.ty.as_str() {
        "rgb" | "color" if param.nums.len() == 3 => {
            let v = Rgb::new(param.nums[0] as f32, param.nums[1] as f32, param.nums[2] as f32);
            if !v.is_finite() || v.min_element() < 0.0 {
                return Err(ctx.err(param.line, format!("parameter '{name}' needs three finite non-negative values")));
            }
            Ok(Some(v))
        }
        "spectrum" if param.nums.len() == 1 => Ok(Some(Rgb::splat(param.nums[0] as f32))),
        "blackbody" => {
            st.warnings.push(format!("{}:{}: blackbody '{name}' is approximated by white", ctx.file, param.line));
            Ok(Some(Rgb::ONE))
        }
        _ => Err(ctx.err(param.line, format!("parameter '{name}': expected \"rgb {name}\" [r g b]"))),
    }
}
