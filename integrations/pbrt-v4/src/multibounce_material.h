// multibounce's models as pbrt-v4 materials: `conductor`, `dielectric` and
// `coatedconductor` with a `"string multibounce"` parameter become MultibounceMaterial /
// CoatedMultibounceMaterial (created by the hook the patch puts in Material::Create);
// without the parameter pbrt-v4's own materials are created, untouched. See
// docs/PBRT_V4.md.

#ifndef PBRT_MULTIBOUNCE_MATERIAL_H
#define PBRT_MULTIBOUNCE_MATERIAL_H

#include <pbrt/bxdfs.h>
#include <pbrt/textures.h>

#include <string>

namespace pbrt {

// A conductor's complex index at the wavelengths, as pbrt-v4's ConductorMaterial computes
// it (from eta and k, or from a reflectance).
template <typename TextureEvaluator>
PBRT_CPU_GPU inline void MultibounceConductorIndex(TextureEvaluator texEval,
                                                   const MaterialEvalContext &ctx,
                                                   SampledWavelengths &lambda,
                                                   SpectrumTexture eta, SpectrumTexture k,
                                                   SpectrumTexture reflectance,
                                                   SampledSpectrum *etas, SampledSpectrum *ks) {
    if (eta) {
        *etas = texEval(eta, ctx, lambda);
        *ks = texEval(k, ctx, lambda);
    } else {
        SampledSpectrum r = Clamp(texEval(reflectance, ctx, lambda), 0, .9999);
        *etas = SampledSpectrum(1.f);
        *ks = 2 * Sqrt(r) / Sqrt(ClampZero(SampledSpectrum(1) - r));
    }
}

// The roughness of a pair of textures, as pbrt-v4's microfacet materials compute it.
template <typename TextureEvaluator>
PBRT_CPU_GPU inline MultibounceAlpha MultibounceRoughness(TextureEvaluator texEval,
                                                         const MaterialEvalContext &ctx,
                                                         FloatTexture u, FloatTexture v,
                                                         bool remap) {
    MultibounceAlpha a{texEval(u, ctx), texEval(v, ctx)};
    if (remap) {
        a.x = TrowbridgeReitzDistribution::RoughnessToAlpha(a.x);
        a.y = TrowbridgeReitzDistribution::RoughnessToAlpha(a.y);
    }
    return a;
}

class MultibounceMaterial {
  public:
    using BxDF = MultibounceBxDF;
    using BSSRDF = void;

    // `conductor` or `dielectric` with "string multibounce": the parameters are
    // pbrt-v4's, plus "integer maxbounces" (10) and "bool uncorrelated" (false).
    static MultibounceMaterial *Create(const std::string &name,
                                       const TextureParameterDictionary &parameters,
                                       Image *normalMap, const FileLoc *loc,
                                       Allocator alloc);

    template <typename TextureEvaluator>
    PBRT_CPU_GPU bool CanEvaluateTextures(TextureEvaluator texEval) const {
        return texEval.CanEvaluate({uRoughness, vRoughness}, {eta, k, reflectance});
    }

    template <typename TextureEvaluator>
    PBRT_CPU_GPU MultibounceBxDF GetBxDF(TextureEvaluator texEval, MaterialEvalContext ctx,
                                         SampledWavelengths &lambda) const {
        MultibounceAlpha alpha =
            MultibounceRoughness(texEval, ctx, uRoughness, vRoughness, remapRoughness);
        if (dielectric)
            return MultibounceBxDF(handle, alpha, dielectricEta);
        SampledSpectrum etas, ks;
        MultibounceConductorIndex(texEval, ctx, lambda, eta, k, reflectance, &etas, &ks);
        return MultibounceBxDF(handle, alpha, etas, ks);
    }

    template <typename TextureEvaluator>
    PBRT_CPU_GPU void GetBSSRDF(TextureEvaluator texEval, MaterialEvalContext ctx,
                                SampledWavelengths &lambda) const {}

    PBRT_CPU_GPU static constexpr bool HasSubsurfaceScattering() { return false; }
    PBRT_CPU_GPU FloatTexture GetDisplacement() const { return displacement; }
    PBRT_CPU_GPU const Image *GetNormalMap() const { return normalMap; }
    static const char *Name() { return "MultibounceMaterial"; }
    std::string ToString() const;

    // Fields set by Create.
    MultibounceHandle handle;
    std::string model;
    bool dielectric = false;
    Float dielectricEta = 1.5f;
    FloatTexture displacement;
    Image *normalMap = nullptr;
    SpectrumTexture eta, k, reflectance;
    FloatTexture uRoughness, vRoughness;
    bool remapRoughness = true;
};

class CoatedMultibounceMaterial {
  public:
    using BxDF = CoatedMultibounceBxDF;
    using BSSRDF = void;

    // `coatedconductor` with "string multibounce": its base is the model; the parameters
    // are pbrt-v4's, plus "integer maxbounces" and "bool uncorrelated" for the base.
    static CoatedMultibounceMaterial *Create(const TextureParameterDictionary &parameters,
                                             Image *normalMap, const FileLoc *loc,
                                             Allocator alloc);

    template <typename TextureEvaluator>
    PBRT_CPU_GPU bool CanEvaluateTextures(TextureEvaluator texEval) const {
        return texEval.CanEvaluate({interfaceURoughness, interfaceVRoughness, thickness, g,
                                    conductorURoughness, conductorVRoughness},
                                   {conductorEta, k, reflectance, albedo});
    }

    template <typename TextureEvaluator>
    PBRT_CPU_GPU CoatedMultibounceBxDF GetBxDF(TextureEvaluator texEval,
                                               const MaterialEvalContext &ctx,
                                               SampledWavelengths &lambda) const {
        // The coat, as pbrt-v4's CoatedConductorMaterial builds it.
        TrowbridgeReitzDistribution interfaceDistrib =
            MultibounceRoughness(texEval, ctx, interfaceURoughness, interfaceVRoughness,
                                 remapRoughness)
                .Distrib();
        Float thick = texEval(thickness, ctx);
        Float ieta = interfaceEta(lambda[0]);
        if (!interfaceEta.template Is<ConstantSpectrum>())
            lambda.TerminateSecondary();
        if (ieta == 0)
            ieta = 1;
        // The base: the model, its index relative to the coat's.
        MultibounceAlpha base = MultibounceRoughness(texEval, ctx, conductorURoughness,
                                                     conductorVRoughness, remapRoughness);
        SampledSpectrum ce, ck;
        MultibounceConductorIndex(texEval, ctx, lambda, conductorEta, k, reflectance, &ce, &ck);
        ce /= ieta;
        ck /= ieta;
        SampledSpectrum a = Clamp(texEval(albedo, ctx, lambda), 0, 1);
        Float gg = Clamp(texEval(g, ctx), -1, 1);
        return CoatedMultibounceBxDF(DielectricBxDF(ieta, interfaceDistrib),
                                     MultibounceBxDF(handle, base, ce, ck),
                                     thick, a, gg, maxDepth, nSamples);
    }

    template <typename TextureEvaluator>
    PBRT_CPU_GPU void GetBSSRDF(TextureEvaluator texEval, const MaterialEvalContext &ctx,
                                SampledWavelengths &lambda, void *) const {}

    PBRT_CPU_GPU static constexpr bool HasSubsurfaceScattering() { return false; }
    PBRT_CPU_GPU FloatTexture GetDisplacement() const { return displacement; }
    PBRT_CPU_GPU const Image *GetNormalMap() const { return normalMap; }
    static const char *Name() { return "CoatedMultibounceMaterial"; }
    std::string ToString() const;

    MultibounceHandle handle;
    std::string model;
    FloatTexture displacement;
    Image *normalMap = nullptr;
    FloatTexture interfaceURoughness, interfaceVRoughness, thickness;
    Spectrum interfaceEta;
    FloatTexture g;
    SpectrumTexture albedo;
    FloatTexture conductorURoughness, conductorVRoughness;
    SpectrumTexture conductorEta, k, reflectance;
    bool remapRoughness = true;
    int maxDepth = 10, nSamples = 1;
};

}  // namespace pbrt

#endif  // PBRT_MULTIBOUNCE_MATERIAL_H
