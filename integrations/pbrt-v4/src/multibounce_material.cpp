// The Create functions of multibounce's pbrt-v4 materials (see multibounce_material.h).

#include <pbrt/materials.h>

#include <pbrt/util/error.h>
#include <pbrt/util/print.h>
#include <pbrt/util/spectrum.h>

#include "multibounce.h"

namespace pbrt {

namespace {

// A roughness pair as pbrt-v4's microfacet materials read it, with `prefix` ("",
// "conductor.").
void ReadRoughness(const TextureParameterDictionary &p, const std::string &prefix,
                   Allocator alloc, FloatTexture *u, FloatTexture *v) {
    *u = p.GetFloatTextureOrNull(prefix + "uroughness", alloc);
    *v = p.GetFloatTextureOrNull(prefix + "vroughness", alloc);
    if (!*u)
        *u = p.GetFloatTexture(prefix + "roughness", 0.f, alloc);
    if (!*v)
        *v = p.GetFloatTexture(prefix + "roughness", 0.f, alloc);
}

// A conductor's eta, k or reflectance as pbrt-v4's conductors read them (copper by default).
void ReadConductor(const TextureParameterDictionary &p, const std::string &prefix,
                   const FileLoc *loc, Allocator alloc, SpectrumTexture *eta,
                   SpectrumTexture *k, SpectrumTexture *reflectance) {
    *eta = p.GetSpectrumTextureOrNull(prefix + "eta", SpectrumType::Unbounded, alloc);
    *k = p.GetSpectrumTextureOrNull(prefix + "k", SpectrumType::Unbounded, alloc);
    *reflectance = p.GetSpectrumTextureOrNull("reflectance", SpectrumType::Albedo, alloc);
    if (*reflectance && (*eta || *k))
        ErrorExit(loc, "multibounce: give either \"reflectance\" or \"%seta\" and \"%sk\", not both.",
                  prefix, prefix);
    if (!*reflectance) {
        if (!*eta)
            *eta = alloc.new_object<SpectrumConstantTexture>(GetNamedSpectrum("metal-Cu-eta"));
        if (!*k)
            *k = alloc.new_object<SpectrumConstantTexture>(GetNamedSpectrum("metal-Cu-k"));
    }
}

// The value of a constant roughness texture (after the remapping), or -1 if it varies.
Float ConstantAlpha(FloatTexture t, bool remap) {
    if (!t.Is<FloatConstantTexture>())
        return -1;
    Float r = t.Cast<FloatConstantTexture>()->Evaluate(TextureEvalContext());
    return remap ? TrowbridgeReitzDistribution::RoughnessToAlpha(r) : r;
}

// The C API handle for `model` with `fresnel`; pbrt-v4's ErrorExit with the C API's
// message (which names the bad value) when it is refused.
MultibounceHandle MakeHandle(const TextureParameterDictionary &p, const std::string &model,
                         Float alphaX, Float alphaY, const std::string &fresnel,
                         const FileLoc *loc) {
    int maxBounces = p.GetOneInt("maxbounces", 10);
    bool uncorrelated = p.GetOneBool("uncorrelated", false);
    char err[512] = {0};
    MbBsdf *handle = nullptr;
    if (mb_bsdf_new_with(model.c_str(), "ggx", Clamp(alphaX, 1e-4f, 4.f), Clamp(alphaY, 1e-4f, 4.f),
                         fresnel.c_str(), (uint32_t)std::max(maxBounces, 0),
                         uncorrelated ? "uncorrelated" : "", &handle, err, sizeof(err)) != MB_OK)
        ErrorExit(loc, "\"string multibounce\" \"%s\": %s", model, err);
    return MultibounceHandle{handle, mb_bsdf_is_stochastic(handle) != 0,
                             mb_bsdf_takes_shading(handle) != 0};
}

}  // namespace

MultibounceMaterial *MultibounceMaterial::Create(const std::string &name,
                                                 const TextureParameterDictionary &parameters,
                                                 Image *normalMap, const FileLoc *loc,
                                                 Allocator alloc) {
    MultibounceMaterial *m = alloc.new_object<MultibounceMaterial>();
    m->model = parameters.GetOneString("multibounce", "");
    m->normalMap = normalMap;
    m->dielectric = name == "dielectric";
    ReadRoughness(parameters, "", alloc, &m->uRoughness, &m->vRoughness);
    m->displacement = parameters.GetFloatTextureOrNull("displacement", alloc);
    m->remapRoughness = parameters.GetOneBool("remaproughness", true);
    Float ax = ConstantAlpha(m->uRoughness, m->remapRoughness),
          ay = ConstantAlpha(m->vRoughness, m->remapRoughness);
    bool constant = ax >= 0 && ay >= 0;
    std::string fresnel = "one";
    if (m->dielectric) {
        // pbrt-v4's dielectric eta: a float or a spectrum (1.5 by default).
        Spectrum eta;
        if (!parameters.GetFloatArray("eta").empty())
            eta = alloc.new_object<ConstantSpectrum>(parameters.GetFloatArray("eta")[0]);
        else
            eta = parameters.GetOneSpectrum("eta", nullptr, SpectrumType::Unbounded, alloc);
        if (!eta)
            eta = alloc.new_object<ConstantSpectrum>(1.5f);
        if (!eta.Is<ConstantSpectrum>())
            ErrorExit(loc, "\"string multibounce\" \"%s\": a multibounce dielectric takes a "
                           "constant \"eta\" (a dispersive spectrum is pbrt-v4's own dielectric's)",
                      m->model);
        m->dielectricEta = eta(550.f);
        if (m->dielectricEta == 1)
            ErrorExit(loc, "\"string multibounce\" \"%s\": \"eta\" 1 is no interface", m->model);
        fresnel = "dielectric:" + std::to_string(m->dielectricEta);
    } else {
        ReadConductor(parameters, "", loc, alloc, &m->eta, &m->k, &m->reflectance);
    }
    m->handle = MakeHandle(parameters, m->model, constant ? ax : 0.1f, constant ? ay : 0.1f,
                           fresnel, loc);
    if (!m->handle.perPoint && (!m->dielectric || !constant))
        ErrorExit(loc, "\"string multibounce\" \"%s\": this model holds tables built for one "
                       "roughness and one Fresnel; pbrt-v4 gives a conductor's Fresnel per "
                       "wavelength. Use cui2023, heitz2016, bitterli2022, wang2022 or single "
                       "(or, for a dielectric, a constant roughness).",
                  m->model);
    return m;
}

std::string MultibounceMaterial::ToString() const {
    return StringPrintf("[ MultibounceMaterial model: %s dielectric: %s eta: %f ]", model,
                        dielectric, dielectricEta);
}

CoatedMultibounceMaterial *CoatedMultibounceMaterial::Create(
    const TextureParameterDictionary &parameters, Image *normalMap, const FileLoc *loc,
    Allocator alloc) {
    CoatedMultibounceMaterial *m = alloc.new_object<CoatedMultibounceMaterial>();
    m->model = parameters.GetOneString("multibounce", "");
    m->normalMap = normalMap;
    ReadRoughness(parameters, "interface.", alloc, &m->interfaceURoughness,
                  &m->interfaceVRoughness);
    m->thickness = parameters.GetFloatTexture("thickness", .01, alloc);
    if (!parameters.GetFloatArray("interface.eta").empty())
        m->interfaceEta =
            alloc.new_object<ConstantSpectrum>(parameters.GetFloatArray("interface.eta")[0]);
    else
        m->interfaceEta = parameters.GetOneSpectrum("interface.eta", nullptr,
                                                    SpectrumType::Unbounded, alloc);
    if (!m->interfaceEta)
        m->interfaceEta = alloc.new_object<ConstantSpectrum>(1.5f);
    ReadRoughness(parameters, "conductor.", alloc, &m->conductorURoughness,
                  &m->conductorVRoughness);
    ReadConductor(parameters, "conductor.", loc, alloc, &m->conductorEta, &m->k,
                  &m->reflectance);
    m->maxDepth = parameters.GetOneInt("maxdepth", 10);
    m->nSamples = parameters.GetOneInt("nsamples", 1);
    m->g = parameters.GetFloatTexture("g", 0.f, alloc);
    m->albedo = parameters.GetSpectrumTexture("albedo", nullptr, SpectrumType::Albedo, alloc);
    if (!m->albedo)
        m->albedo = alloc.new_object<SpectrumConstantTexture>(alloc.new_object<ConstantSpectrum>(0.f));
    m->displacement = parameters.GetFloatTextureOrNull("displacement", alloc);
    m->remapRoughness = parameters.GetOneBool("remaproughness", true);
    m->handle = MakeHandle(parameters, m->model, 0.1f, 0.1f, "one", loc);
    if (!m->handle.perPoint)
        ErrorExit(loc, "\"string multibounce\" \"%s\": a coat's base takes cui2023, heitz2016, "
                       "bitterli2022, wang2022 or single (this model holds tables built for one "
                       "roughness and one Fresnel)",
                  m->model);
    return m;
}

std::string CoatedMultibounceMaterial::ToString() const {
    return StringPrintf("[ CoatedMultibounceMaterial model: %s ]", model);
}

}  // namespace pbrt
