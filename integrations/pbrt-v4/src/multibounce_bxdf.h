// multibounce's models as a pbrt-v4 BxDF: MultibounceBxDF (a rough conductor or dielectric
// from the C API, crates/multibounce-capi) and CoatedMultibounceBxDF (pbrt-v4's
// LayeredBxDF with a MultibounceBxDF base). integrations/pbrt-v4/apply.sh copies this
// file into pbrt-v4's src/pbrt/ and its patch includes it at the end of bxdfs.h; see
// docs/PBRT_V4.md. Written against pbrt-v4's public interfaces; CPU only.

#ifndef PBRT_MULTIBOUNCE_BXDF_H
#define PBRT_MULTIBOUNCE_BXDF_H

#include <pbrt/options.h>
#include <pbrt/util/hash.h>
#include <pbrt/util/scattering.h>
#include <pbrt/util/spectrum.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "multibounce.h"

namespace pbrt {

static_assert(NSpectrumSamples <= MB_MAX_CHANNELS, "more wavelengths than the C API's channels");

// A C API handle and what the material learnt of it once, at scene creation.
struct MultibounceHandle {
    const MbBsdf *bsdf = nullptr;
    bool stochastic = false;  // mb_bsdf_is_stochastic: the walks, whose MIS pdf is floored
    bool perPoint = true;     // mb_bsdf_takes_shading: roughness given per call
};

// A roughness as pbrt-v4's microfacet materials compute it (remapped if asked).
struct MultibounceAlpha {
    Float x = 0.1f, y = 0.1f;
    TrowbridgeReitzDistribution Distrib() const { return TrowbridgeReitzDistribution(x, y); }
};

class MultibounceBxDF {
  public:
    MultibounceBxDF() = default;
    // A conductor: a handle made with Fresnel "one", the wavelengths' eta and k per call.
    MultibounceBxDF(MultibounceHandle handle, MultibounceAlpha alpha, SampledSpectrum eta,
                    SampledSpectrum k)
        : handle(handle), distrib(alpha.Distrib()), etaC(eta), kC(k), dielectric(false) {
        SetAlpha(alpha.x, alpha.y);
    }
    // A dielectric: a handle made with "dielectric:ETA" (the same eta given here, for the
    // smooth case, which is pbrt-v4's own DielectricBxDF).
    MultibounceBxDF(MultibounceHandle handle, MultibounceAlpha alpha, Float eta)
        : handle(handle), distrib(alpha.Distrib()), etaD(eta), dielectric(true) {
        SetAlpha(alpha.x, alpha.y);
    }

    BxDFFlags Flags() const {
        if (distrib.EffectivelySmooth())
            return dielectric ? DielectricBxDF(etaD, distrib).Flags()
                              : BxDFFlags::SpecularReflection;
        return dielectric ? BxDFFlags::GlossyReflection | BxDFFlags::GlossyTransmission
                          : BxDFFlags::GlossyReflection;
    }

    // pbrt-v4's wo (the camera side in radiance transport) is the C API's wi. A
    // conductor is two-sided, as pbrt-v4's ConductorBxDF: seen from below, mirrored in z.
    SampledSpectrum f(Vector3f wo, Vector3f wi, TransportMode mode) const {
        if (distrib.EffectivelySmooth())
            return SmoothF(wo, wi, mode);
        if (!dielectric && wo.z < 0) {
            wo.z = -wo.z;
            wi.z = -wi.z;
        }
        MbShading s = Shading();
        float out[MB_MAX_CHANNELS] = {0};
        // Deterministic in its arguments, as LayeredBxDF seeds its own walks.
        mb_bsdf_eval_at(handle.bsdf, &s, Vec(wo), Vec(wi), Mode(mode), Hash(GetOptions().seed, wo),
                        Hash(wi), out, nullptr);
        return Spread(out);
    }

    pstd::optional<BSDFSample> Sample_f(
        Vector3f wo, Float uc, Point2f u, TransportMode mode,
        BxDFReflTransFlags sampleFlags = BxDFReflTransFlags::All) const {
        if (distrib.EffectivelySmooth())
            return SmoothSample(wo, uc, u, mode, sampleFlags);
        bool below = !dielectric && wo.z < 0;
        if (below)
            wo.z = -wo.z;
        MbShading s = Shading();
        MbSample smp;
        float w[MB_MAX_CHANNELS] = {0};
        float u0 = std::min<Float>(u[0], OneMinusEpsilon), u1 = std::min<Float>(u[1], OneMinusEpsilon);
        if (mb_bsdf_sample_at(handle.bsdf, &s, Vec(wo), std::min<Float>(uc, OneMinusEpsilon), u0, u1,
                              Mode(mode), Hash(GetOptions().seed, wo), Hash(uc, u), &smp,
                              w) != MB_OK)
            return {};
        bool transmits = smp.transmission != 0;
        SampledSpectrum weight = Spread(w);
        if (!Allowed(sampleFlags, transmits) || !weight)
            return {};
        Vector3f wi(smp.wo.x, smp.wo.y, below ? -smp.wo.z : smp.wo.z);
        // The MIS pdf with PDF()'s floor (see there); pbrt-v4 drops a sample of pdf 0.
        Float pdf = std::max<Float>(smp.pdf, MisFloor);
        // The C API gives the weight f |cos| / pdf: pbrt-v4 wants f.
        SampledSpectrum f = weight * (pdf / AbsCosTheta(wi));
        BxDFFlags flags = transmits ? BxDFFlags::GlossyTransmission : BxDFFlags::GlossyReflection;
        return BSDFSample(f, wi, pdf, flags, smp.eta, smp.pdf_is_density == 0);
    }

    Float PDF(Vector3f wo, Vector3f wi, TransportMode mode,
              BxDFReflTransFlags sampleFlags = BxDFReflTransFlags::All) const {
        if (distrib.EffectivelySmooth())
            return SmoothPDF(wo, wi, mode, sampleFlags);
        if (!Allowed(sampleFlags, SameHemisphere(wo, wi) == false))
            return 0;
        if (!dielectric && wo.z < 0) {
            wo.z = -wo.z;
            wi.z = -wi.z;
        }
        MbShading s = Shading();
        Float pdf = mb_bsdf_pdf_at(handle.bsdf, &s, Vec(wo), Vec(wi));
        // A walk may leave where its MIS pdf is 0 (a dielectric walk's MIS pdf is single
        // scattering's), and pbrt-v4 leaves a uniform environment to BSDF sampling alone
        // (allowIncompletePDF): the MIS pdf must be positive wherever the walk goes, or
        // those paths get weight 0 (a heitz2016 glass furnace at alpha 1 measured 0.78,
        // with 5-56 % of the samples there). A floor keeps every weight consistent: the
        // integrators use this PDF for both strategies (pdfIsProportional).
        return handle.stochastic && (dielectric || (wo.z > 0 && wi.z > 0)) ? std::max(pdf, MisFloor) : pdf;
    }

    void Regularize() {
        distrib.Regularize();
        // TrowbridgeReitzDistribution::Regularize doubles an alpha under 0.3, to at most 0.3.
        auto reg = [](Float a) { return a < 0.3f ? Clamp(2 * a, 0.1f, 0.3f) : a; };
        SetAlpha(reg(alphaX), reg(alphaY));
    }

    std::string ToString() const {
        return std::string("[ MultibounceBxDF ") + (dielectric ? "dielectric" : "conductor") +
               " alpha " + std::to_string(alphaX) + " " + std::to_string(alphaY) + " ]";
    }

    static constexpr const char *Name() { return "MultibounceBxDF"; }

  private:
    // The MIS pdf's floor for the stochastic walks (its square a normal float).
    static constexpr Float MisFloor = 1e-15f;

    void SetAlpha(Float ax, Float ay) {
        alphaX = Clamp(ax, 1e-4f, 4.f);
        alphaY = Clamp(ay, 1e-4f, 4.f);
    }

    static MbVec3 Vec(Vector3f v) { return MbVec3{float(v.x), float(v.y), float(v.z)}; }
    static int32_t Mode(TransportMode m) {
        return m == TransportMode::Radiance ? MB_RADIANCE : MB_IMPORTANCE;
    }
    static bool Allowed(BxDFReflTransFlags flags, bool transmits) {
        return transmits ? bool(flags & BxDFReflTransFlags::Transmission)
                         : bool(flags & BxDFReflTransFlags::Reflection);
    }

    MbShading Shading() const {
        MbShading s{};
        if (handle.perPoint) {
            s.alpha_x = alphaX;
            s.alpha_y = alphaY;
        }
        if (!dielectric) {
            s.channels = NSpectrumSamples;
            for (int c = 0; c < NSpectrumSamples; ++c) {
                s.eta[c] = etaC[c];
                s.k[c] = kC[c];
            }
        }
        return s;
    }

    // The C API's values: one per wavelength for a conductor; a dielectric's three RGB
    // channels are equal.
    SampledSpectrum Spread(const float *v) const {
        SampledSpectrum r;
        for (int c = 0; c < NSpectrumSamples; ++c)
            r[c] = dielectric ? v[0] : v[c];
        return r;
    }

    // Below pbrt-v4's own smoothness threshold, its specular BxDFs (multiple bounces do
    // not change a mirror).
    SampledSpectrum SmoothF(Vector3f wo, Vector3f wi, TransportMode mode) const {
        return dielectric ? DielectricBxDF(etaD, distrib).f(wo, wi, mode)
                          : ConductorBxDF(distrib, etaC, kC).f(wo, wi, mode);
    }
    pstd::optional<BSDFSample> SmoothSample(Vector3f wo, Float uc, Point2f u,
                                            TransportMode mode,
                                            BxDFReflTransFlags flags) const {
        return dielectric ? DielectricBxDF(etaD, distrib).Sample_f(wo, uc, u, mode, flags)
                          : ConductorBxDF(distrib, etaC, kC).Sample_f(wo, uc, u, mode, flags);
    }
    Float SmoothPDF(Vector3f wo, Vector3f wi, TransportMode mode,
                    BxDFReflTransFlags flags) const {
        return dielectric ? DielectricBxDF(etaD, distrib).PDF(wo, wi, mode, flags)
                          : ConductorBxDF(distrib, etaC, kC).PDF(wo, wi, mode, flags);
    }

    MultibounceHandle handle;
    TrowbridgeReitzDistribution distrib;
    Float alphaX = 0.1f, alphaY = 0.1f;
    SampledSpectrum etaC, kC;
    Float etaD = 1.5f;
    bool dielectric = false;
};

// pbrt-v4's coated conductor with a multibounce base.
class CoatedMultibounceBxDF : public LayeredBxDF<DielectricBxDF, MultibounceBxDF, true> {
  public:
    using LayeredBxDF::LayeredBxDF;
    static constexpr const char *Name() { return "CoatedMultibounceBxDF"; }
};

}  // namespace pbrt

#endif  // PBRT_MULTIBOUNCE_BXDF_H
