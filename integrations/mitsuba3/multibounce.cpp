// The native Mitsuba 3 BSDF plugin `multibounce`: <bsdf type="multibounce"> in XML scenes
// and `mi.load_dict`, calling the multibounce C API (crates/multibounce-capi). Built
// against an installed Mitsuba 3 wheel by integrations/mitsuba3/build.sh; docs/MITSUBA.md
// says what it takes and how it behaves. Written from Mitsuba's public headers and
// documentation; no Mitsuba source is copied.
//
// Variants: scalar_rgb and scalar_spectral call the C API once per lane (native speed);
// llvm_ad_rgb hands whole wavefronts to the C API, which needs Dr.Jit's evaluated mode
// (symbolic loops and calls off on the rendering thread: `mitsuba -W -W`, or dr.set_flag).

#include <mitsuba/core/properties.h>
#include <mitsuba/core/string.h>
#include <mitsuba/render/bsdf.h>
#include <mitsuba/render/ior.h>
#include <mitsuba/render/texture.h>
#include <nanothread/nanothread.h>

#include <algorithm>
#include <cstring>
#include <string>
#include <vector>

#include "multibounce.h"

NAMESPACE_BEGIN(mitsuba)

namespace mbplugin {

// Dr.Jit's array layouts depend on the instruction set the wheel was built for
// (-march=haswell): a plugin compiled without it links and loads but reads garbage.
static_assert(sizeof(dr::Array<float, 3>) == 16,
              "build with the wheel's flags (-march=haswell): Dr.Jit's packed layouts differ");

inline uint32_t bits(float f) {
    uint32_t u;
    std::memcpy(&u, &f, sizeof(u));
    return u;
}

// A splitmix-style hash of float bits: the seed of a lane's random stream, so that eval,
// pdf and sample are deterministic functions of their arguments.
inline uint64_t mix(uint64_t h, float v) {
    h ^= bits(v);
    h = (h + 0x9E3779B97F4A7C15ull) * 0xBF58476D1CE4E5B9ull;
    return h ^ (h >> 31);
}

inline MbVec3 vec(const float *v) { return MbVec3{ v[0], v[1], v[2] }; }

// What one lane needs: directions, sample values, the roughness and Fresnel there.
struct Lane {
    float wi[3];
    float wo[3];    // eval and pdf: the outgoing direction
    float u[3];     // sample: (sample1, sample2.x, sample2.y)
    float alpha[2];
    float eta[4], k[4];
    bool active;
};

// What is asked of a lane.
enum Want : uint32_t { Eval = 1, Pdf = 2, Sample = 4 };

// What one lane gives back.
struct Out {
    float f[4];     // eval: f |cos theta_o|
    float pdf;      // eval / pdf: the MIS pdf of wo
    bool f_valid;
    float w[4];     // sample: the weight
    float s_pdf, s_wo[3], s_eta;
    uint32_t lobe;  // sample: 0 reflection, 1 transmission
    bool s_valid;
};

// The configuration every lane of one BSDF shares.
struct Config {
    const MbBsdf *bsdf = nullptr;
    uint32_t channels = 0;    // Fresnel channels given per call (0: the handle's)
    uint32_t values = 3;      // values wanted back: 3 (RGB) or 4 (spectral)
    bool per_point = false;   // roughness given per call
    bool dielectric = false;
    bool reflection = true, transmission = true; // the context's lobes
    int32_t mode = MB_RADIANCE;

    MbShading shading(const Lane &l) const {
        MbShading s{};
        if (per_point) {
            s.alpha_x = std::clamp(l.alpha[0], 1e-4f, 4.f);
            s.alpha_y = std::clamp(l.alpha[1], 1e-4f, 4.f);
        }
        s.channels = channels;
        for (uint32_t c = 0; c < channels; ++c) {
            s.eta[c] = l.eta[c];
            s.k[c] = l.k[c];
        }
        return s;
    }

    // Copies the C API's channels into `out` (the handle's Fresnel is one value per
    // channel of RGB; a spectral variant takes the first, all three being equal).
    void spread(const float *f, float scale, float *out) const {
        for (uint32_t c = 0; c < values; ++c)
            out[c] = scale * f[channels == 0 ? std::min(c, 2u) : c];
    }

    bool lobe_enabled(bool transmits) const { return transmits ? transmission : reflection; }

    Out run(const Lane &l, uint32_t want) const {
        Out o{};
        if (!l.active)
            return o;
        MbShading s = shading(l);
        if (want & (Eval | Pdf))
            eval(l, s, want, o);
        if (want & Sample)
            sample(l, s, o);
        return o;
    }

    void eval(const Lane &l, const MbShading &s, uint32_t want, Out &o) const {
        bool transmits = l.wi[2] * l.wo[2] < 0.f;
        if (!lobe_enabled(transmits) || (!dielectric && (l.wi[2] <= 0.f || l.wo[2] <= 0.f)))
            return;
        if (!(want & Eval)) {
            o.pdf = mb_bsdf_pdf_at(bsdf, &s, vec(l.wi), vec(l.wo));
            o.f_valid = true;
            return;
        }
        uint64_t seed = 0x6d62ull;
        for (int i = 0; i < 3; ++i)
            seed = mix(mix(seed, l.wi[i]), l.wo[i]);
        float f[8] = { 0 }, pdf = 0.f;
        if (mb_bsdf_eval_at(bsdf, &s, vec(l.wi), vec(l.wo), mode, seed >> 1, 0, f,
                            (want & Pdf) ? &pdf : nullptr) != MB_OK)
            return;
        spread(f, std::abs(l.wo[2]), o.f);
        o.pdf = pdf;
        o.f_valid = true;
    }

    void sample(const Lane &l, const MbShading &s, Out &o) const {
        if (!dielectric && l.wi[2] <= 0.f)
            return;
        uint64_t seed = 0x73616dull;
        for (int i = 0; i < 3; ++i)
            seed = mix(mix(seed, l.u[i]), l.wi[i]);
        // Sample values in [0, 1): Mitsuba's samplers may return 1 - 2^-24 at most.
        float u[3];
        for (int i = 0; i < 3; ++i)
            u[i] = std::min(std::max(l.u[i], 0.f), 0x1.fffffep-1f);
        MbSample smp{};
        float w[8] = { 0 };
        if (mb_bsdf_sample_at(bsdf, &s, vec(l.wi), u[0], u[1], u[2], mode, seed >> 1, 1, &smp, w) != MB_OK)
            return;
        // A lobe the context leaves out: the sample is dropped (the estimate stays
        // unbiased for the requested lobes; the pdf is the whole BSDF's).
        if (!lobe_enabled(smp.transmission != 0))
            return;
        spread(w, 1.f, o.w);
        // A walk may leave where the MIS pdf is 0 (a dielectric walk's MIS pdf is single
        // scattering's): Mitsuba drops a sample of pdf 0, so it gets a tiny one; its MIS
        // weight is then 0 and next-event estimation's 1, as pdf() = 0 says.
        o.s_pdf = smp.pdf > 0.f ? smp.pdf : 1e-20f;
        o.s_wo[0] = smp.wo.x;
        o.s_wo[1] = smp.wo.y;
        o.s_wo[2] = smp.wo.z;
        o.s_eta = smp.eta;
        o.lobe = smp.transmission != 0 ? 1u : 0u;
        o.s_valid = std::any_of(o.w, o.w + values, [](float v) { return v > 0.f; });
    }
};

} // namespace mbplugin

template <typename Float, typename Spectrum>
class Multibounce final : public BSDF<Float, Spectrum> {
public:
    MI_IMPORT_BASE(BSDF, m_flags, m_components)
    MI_IMPORT_TYPES(Texture)

    using Lane = mbplugin::Lane;
    using Out = mbplugin::Out;
    static constexpr uint32_t Values = is_spectral_v<Spectrum> ? 4 : 3;

    Multibounce(const Properties &props) : Base(props) {
        static_assert(!is_polarized_v<Spectrum>, "multibounce: polarized variants are not supported");
        m_model = std::string(props.get<std::string_view>("model", "cui2023"));
        std::string distr = string::to_lower(std::string(props.get<std::string_view>("distribution", "beckmann")));
        if (distr != "beckmann" && distr != "ggx")
            Throw("multibounce: invalid distribution \"%s\", must be \"beckmann\" or \"ggx\"!", distr);

        if (props.has_property("alpha_u") || props.has_property("alpha_v")) {
            if (!props.has_property("alpha_u") || !props.has_property("alpha_v"))
                Throw("multibounce: both 'alpha_u' and 'alpha_v' must be specified.");
            if (props.has_property("alpha"))
                Throw("multibounce: specify either 'alpha' or 'alpha_u'/'alpha_v', not both.");
            m_alpha_u = props.get_unbounded_texture<Texture>("alpha_u");
            m_alpha_v = props.get_unbounded_texture<Texture>("alpha_v");
        } else {
            m_alpha_u = m_alpha_v = props.get_unbounded_texture<Texture>("alpha", 0.1f);
        }
        bool anisotropic = m_alpha_u != m_alpha_v;

        uint32_t max_bounces = (uint32_t) props.get<int>("max_bounces", 10);
        bool uncorrelated = props.get<bool>("uncorrelated", false);
        std::string options = std::string(props.get<std::string_view>("options", ""));
        if (uncorrelated)
            options = options.empty() ? "uncorrelated" : options + ",uncorrelated";

        // The dielectric mode: roughdielectric's int_ior / ext_ior (names or values).
        m_cfg.dielectric = props.get<bool>("dielectric", false) || props.has_property("int_ior") ||
                           props.has_property("ext_ior");
        std::string fresnel = "one";
        std::string_view material = props.get<std::string_view>("material", "none");
        if (m_cfg.dielectric) {
            if (props.has_property("eta") || props.has_property("k") || material != "none")
                Throw("multibounce: a dielectric takes 'int_ior' / 'ext_ior', not 'eta', 'k' or 'material'.");
            ScalarFloat int_ior = lookup_ior(props, "int_ior", "bk7");
            ScalarFloat ext_ior = lookup_ior(props, "ext_ior", "air");
            if (int_ior <= 0.f || ext_ior <= 0.f || int_ior == ext_ior)
                Throw("multibounce: 'int_ior' and 'ext_ior' must be positive and differ!");
            fresnel = "dielectric:" + std::to_string(int_ior / ext_ior);
        } else if (props.has_property("eta") || props.has_property("k")) {
            if (material != "none")
                Throw("multibounce: specify either (eta, k) or material, not both.");
            m_eta = props.get_unbounded_texture<Texture>("eta", 0.f);
            m_k = props.get_unbounded_texture<Texture>("k", 1.f);
        } else if (material != "none") {
            // Mitsuba's own measured data (integrated to RGB, or sampled per wavelength).
            std::tie(m_eta, m_k) = complex_ior_from_file<Spectrum, Texture>(material);
        }
        if (m_eta)
            m_cfg.channels = Values;
        if (props.has_property("specular_reflectance"))
            m_specular = props.get_texture<Texture>("specular_reflectance", 1.f);

        // One handle; roughness and Fresnel go per call where they vary. A constant
        // roughness is checked as given; a texture is clamped to [1e-4, 4] per call.
        auto handle_alpha = [&](const ref<Texture> &t) {
            ScalarFloat a = scalar(t->mean());
            return t->is_spatially_varying() ? std::clamp(a, 1e-4f, 4.f) : a;
        };
        ScalarFloat alpha_x = handle_alpha(m_alpha_u), alpha_y = handle_alpha(m_alpha_v);
        char err[512] = { 0 };
        MbBsdf *bsdf = nullptr;
        if (mb_bsdf_new_with(m_model.c_str(), distr.c_str(), alpha_x, alpha_y, fresnel.c_str(), max_bounces,
                             options.c_str(), &bsdf, err, sizeof(err)) != MB_OK)
            Throw("multibounce: %s", err);
        m_bsdf = bsdf;
        m_cfg.bsdf = bsdf;
        m_cfg.values = Values;
        m_cfg.per_point = mb_bsdf_takes_shading(bsdf) != 0;
        if (!m_cfg.per_point) {
            if (m_alpha_u->is_spatially_varying() || m_alpha_v->is_spatially_varying())
                Throw("multibounce: model \"%s\" holds tables built for one roughness: 'alpha' must be "
                      "a constant (cui2023, heitz2016, bitterli2022, wang2022 and single take textures).",
                      m_model);
            if (m_cfg.channels != 0)
                Throw("multibounce: model \"%s\" holds tables built for one Fresnel: it renders only "
                      "material=\"none\" (F = 1) or the dielectric mode here; cui2023, heitz2016, "
                      "bitterli2022, wang2022 and single take 'material', 'eta' and 'k'.",
                      m_model);
        }

        if (m_cfg.dielectric) {
            BSDFFlags extra = anisotropic ? BSDFFlags::Anisotropic : BSDFFlags(0);
            m_components.push_back(BSDFFlags::GlossyReflection | BSDFFlags::FrontSide | BSDFFlags::BackSide | extra);
            m_components.push_back(BSDFFlags::GlossyTransmission | BSDFFlags::FrontSide | BSDFFlags::BackSide |
                                   BSDFFlags::NonSymmetric | extra);
            m_flags = m_components[0] | m_components[1];
        } else {
            m_flags = BSDFFlags::GlossyReflection | BSDFFlags::FrontSide;
            if (anisotropic)
                m_flags = m_flags | BSDFFlags::Anisotropic;
            m_components.push_back(m_flags);
        }
    }

    ~Multibounce() override { mb_bsdf_free(m_bsdf); }

    void traverse(TraversalCallback *cb) override {
        if (m_alpha_u == m_alpha_v) {
            cb->put("alpha", m_alpha_u, ParamFlags::NonDifferentiable);
        } else {
            cb->put("alpha_u", m_alpha_u, ParamFlags::NonDifferentiable);
            cb->put("alpha_v", m_alpha_v, ParamFlags::NonDifferentiable);
        }
        if (m_eta) {
            cb->put("eta", m_eta, ParamFlags::NonDifferentiable);
            cb->put("k", m_k, ParamFlags::NonDifferentiable);
        }
        if (m_specular)
            cb->put("specular_reflectance", m_specular, ParamFlags::NonDifferentiable);
    }

    std::pair<BSDFSample3f, Spectrum> sample(const BSDFContext &ctx, const SurfaceInteraction3f &si,
                                             Float sample1, const Point2f &sample2,
                                             Mask active) const override {
        MI_MASKED_FUNCTION(ProfilerPhase::BSDFSample, active);
        Result r = run(ctx, si, Vector3f(0.f), sample1, sample2, active, mbplugin::Sample);
        return { r.bs, r.weight };
    }

    Spectrum eval(const BSDFContext &ctx, const SurfaceInteraction3f &si, const Vector3f &wo,
                  Mask active) const override {
        MI_MASKED_FUNCTION(ProfilerPhase::BSDFEvaluate, active);
        return run(ctx, si, wo, 0.f, Point2f(0.f), active, mbplugin::Eval).f;
    }

    Float pdf(const BSDFContext &ctx, const SurfaceInteraction3f &si, const Vector3f &wo,
              Mask active) const override {
        MI_MASKED_FUNCTION(ProfilerPhase::BSDFEvaluate, active);
        return run(ctx, si, wo, 0.f, Point2f(0.f), active, mbplugin::Pdf).pdf;
    }

    std::pair<Spectrum, Float> eval_pdf(const BSDFContext &ctx, const SurfaceInteraction3f &si,
                                        const Vector3f &wo, Mask active) const override {
        MI_MASKED_FUNCTION(ProfilerPhase::BSDFEvaluate, active);
        Result r = run(ctx, si, wo, 0.f, Point2f(0.f), active, mbplugin::Eval | mbplugin::Pdf);
        return { r.f, r.pdf };
    }

    // One hand-off for both (what Mitsuba's path integrator calls at every vertex).
    std::tuple<Spectrum, Float, BSDFSample3f, Spectrum>
    eval_pdf_sample(const BSDFContext &ctx, const SurfaceInteraction3f &si, const Vector3f &wo,
                    Float sample1, const Point2f &sample2, Mask active) const override {
        MI_MASKED_FUNCTION(ProfilerPhase::BSDFSample, active);
        Result r = run(ctx, si, wo, sample1, sample2, active,
                       mbplugin::Eval | mbplugin::Pdf | mbplugin::Sample);
        return { r.f, r.pdf, r.bs, r.weight };
    }

    std::string to_string() const override {
        std::ostringstream oss;
        oss << "Multibounce[" << std::endl
            << "  model = \"" << m_model << "\"," << std::endl
            << "  alpha_u = " << string::indent(m_alpha_u) << "," << std::endl
            << "  alpha_v = " << string::indent(m_alpha_v) << std::endl
            << "]";
        return oss.str();
    }

    MI_DECLARE_CLASS(Multibounce)

private:
    // The columns of a lane's results: f (Values), pdf, f valid, weight (Values), sample
    // pdf, wo (3), eta, lobe, sample valid.
    static constexpr size_t FCol = 0, PdfCol = Values, FValidCol = Values + 1, WCol = Values + 2,
                            SPdfCol = 2 * Values + 2, WoCol = 2 * Values + 3, EtaCol = 2 * Values + 6,
                            LobeCol = 2 * Values + 7, SValidCol = 2 * Values + 8, Columns = 2 * Values + 9;
    using Row = std::array<float, Columns>;

    struct Result {
        Spectrum f;
        Float pdf;
        BSDFSample3f bs;
        Spectrum weight;
    };

    static ScalarFloat scalar(const Float &v) {
        if constexpr (dr::is_jit_v<Float>)
            return dr::slice(v, 0);
        else
            return v;
    }

    static void row_of(const Out &o, Row &r) {
        for (size_t c = 0; c < Values; ++c) {
            r[FCol + c] = o.f[c];
            r[WCol + c] = o.w[c];
        }
        r[PdfCol] = o.pdf;
        r[FValidCol] = o.f_valid ? 1.f : 0.f;
        r[SPdfCol] = o.s_pdf;
        for (size_t i = 0; i < 3; ++i)
            r[WoCol + i] = o.s_wo[i];
        r[EtaCol] = o.s_eta;
        r[LobeCol] = (float) o.lobe;
        r[SValidCol] = o.s_valid ? 1.f : 0.f;
    }

    static Spectrum spectrum(const std::array<Float, Columns> &c, size_t first) {
        if constexpr (is_spectral_v<Spectrum>) {
            Spectrum s;
            for (size_t i = 0; i < 4; ++i)
                s[i] = c[first + i];
            return s;
        } else {
            return Spectrum(c[first], c[first + 1], c[first + 2]);
        }
    }

    // Everything `want` asks, for every lane: the context read once, the textures
    // evaluated at `si`, then the lanes (directly in the scalar variants, as one evaluated
    // wavefront on Dr.Jit's thread pool in the JIT ones).
    Result run(const BSDFContext &ctx, const SurfaceInteraction3f &si, const Vector3f &wo,
               const Float &sample1, const Point2f &sample2, Mask active, uint32_t want) const {
        mbplugin::Config cfg = m_cfg;
        cfg.mode = ctx.mode == TransportMode::Radiance ? MB_RADIANCE : MB_IMPORTANCE;
        cfg.reflection = ctx.is_enabled(BSDFFlags::GlossyReflection, 0);
        cfg.transmission = m_cfg.dielectric && ctx.is_enabled(BSDFFlags::GlossyTransmission, 1);
        Result r{ 0.f, 0.f, dr::zeros<BSDFSample3f>(), 0.f };
        if (!cfg.reflection && !cfg.transmission)
            return r;
        Float au = 0.f, av = 0.f;
        UnpolarizedSpectrum eta = 0.f, k = 0.f;
        if (m_cfg.per_point) {
            au = m_alpha_u->eval_1(si, active);
            av = m_alpha_v->eval_1(si, active);
        }
        if (m_eta) {
            eta = m_eta->eval(si, active);
            k = m_k->eval(si, active);
        }
        Vector3f u(sample1, sample2.x(), sample2.y());
        std::array<Float, Columns> c;
        Mask live = active;
        if constexpr (!dr::is_jit_v<Float>) {
            Lane l{};
            for (int i = 0; i < 3; ++i) {
                l.wi[i] = si.wi[i];
                l.wo[i] = wo[i];
                l.u[i] = u[i];
            }
            l.alpha[0] = au;
            l.alpha[1] = av;
            for (uint32_t ch = 0; ch < m_cfg.channels; ++ch) {
                l.eta[ch] = eta[ch];
                l.k[ch] = k[ch];
            }
            l.active = active;
            Row row{};
            row_of(cfg.run(l, want), row);
            for (size_t i = 0; i < Columns; ++i)
                c[i] = row[i];
        } else {
            if (jit_flag(JitFlag::SymbolicScope))
                Throw("multibounce: called inside a symbolic loop or call: in the JIT variants the plugin "
                      "needs Dr.Jit's evaluated mode on the rendering thread (`mitsuba -W -W`, or in "
                      "Python dr.set_flag(dr.JitFlag.SymbolicLoops, False) and "
                      "dr.set_flag(dr.JitFlag.SymbolicCalls, False) before rendering)");
            size_t n = dr::width(si.wi, wo, u, active, au, av, eta, k);
            // Inputs, full width: wi, wo, u, alpha (2), then eta and k per channel, active.
            std::vector<Float> in;
            auto push = [&](const Float &v) { in.push_back(dr::detach(v) + dr::zeros<Float>(n)); };
            bool want_dir = want & (mbplugin::Eval | mbplugin::Pdf), want_u = want & mbplugin::Sample;
            for (int i = 0; i < 3; ++i)
                push(si.wi[i]);
            for (int i = 0; i < 3; ++i)
                push(want_dir ? wo[i] : Float(0.f));
            for (int i = 0; i < 3; ++i)
                push(want_u ? u[i] : Float(0.f));
            push(au);
            push(av);
            for (uint32_t ch = 0; ch < m_cfg.channels; ++ch) {
                push(eta[ch]);
                push(k[ch]);
            }
            push(dr::select(active, Float(1.f), Float(0.f)));
            for (Float &v : in)
                dr::schedule(v);
            dr::eval();
            dr::sync_thread();
            std::vector<const float *> p;
            for (const Float &v : in)
                p.push_back(v.data());
            std::vector<float> res(n * Columns);
            uint32_t channels = m_cfg.channels;
            drjit::parallel_for(drjit::blocked_range<size_t>(0, n, 4096), [&](drjit::blocked_range<size_t> range) {
                for (size_t j = range.begin(); j != range.end(); ++j) {
                    Lane l{};
                    for (int i = 0; i < 3; ++i) {
                        l.wi[i] = p[i][j];
                        l.wo[i] = p[3 + i][j];
                        l.u[i] = p[6 + i][j];
                    }
                    l.alpha[0] = p[9][j];
                    l.alpha[1] = p[10][j];
                    for (uint32_t ch = 0; ch < channels; ++ch) {
                        l.eta[ch] = p[11 + 2 * ch][j];
                        l.k[ch] = p[12 + 2 * ch][j];
                    }
                    l.active = p[11 + 2 * channels][j] > 0.5f;
                    Row row{};
                    row_of(cfg.run(l, want), row);
                    for (size_t i = 0; i < Columns; ++i)
                        res[i * n + j] = row[i];
                }
            });
            for (size_t i = 0; i < Columns; ++i)
                c[i] = dr::load<Float>(res.data() + i * n, n);
        }
        Spectrum specular = m_specular ? m_specular->eval(si, active) : Spectrum(1.f);
        if (want & (mbplugin::Eval | mbplugin::Pdf)) {
            Mask valid = live && c[FValidCol] > 0.5f;
            r.f = (spectrum(c, FCol) * specular) & valid;
            r.pdf = dr::select(valid, c[PdfCol], 0.f);
        }
        if (want & mbplugin::Sample) {
            Mask valid = live && c[SValidCol] > 0.5f;
            r.bs.wo = Vector3f(c[WoCol], c[WoCol + 1], c[WoCol + 2]);
            r.bs.pdf = dr::select(valid, c[SPdfCol], 0.f);
            r.bs.eta = dr::select(valid, c[EtaCol], 1.f);
            Mask transmits = valid && c[LobeCol] > 0.5f;
            r.bs.sampled_component = dr::select(transmits, UInt32(1), UInt32(0));
            r.bs.sampled_type = dr::select(transmits, UInt32(+BSDFFlags::GlossyTransmission),
                                           UInt32(+BSDFFlags::GlossyReflection));
            r.weight = (spectrum(c, WCol) * specular) & valid;
        }
        return r;
    }

    std::string m_model;
    ref<Texture> m_alpha_u, m_alpha_v, m_eta, m_k, m_specular;
    MbBsdf *m_bsdf = nullptr;
    mbplugin::Config m_cfg;

    MI_TRAVERSE_CB(Base, m_alpha_u, m_alpha_v, m_eta, m_k, m_specular)
};

// Registers the variants this plugin is built for (scalar_rgb is required by Mitsuba's
// plugin manager; the others are compiled in when MB_VARIANT_* is defined).
extern "C" MI_EXPORT void init_plugin(std::string_view name, PluginRegisterFn fn) {
#define MB_REGISTER(variant, ...)                                                                   \
    fn(name, variant, Multibounce<__VA_ARGS__>::Type,                                               \
       [](void *, const Properties &p) -> ref<Object> { return new Multibounce<__VA_ARGS__>(p); })
    MB_REGISTER("scalar_rgb", float, Color<float, 3>);
    MB_REGISTER("scalar_spectral", float, Spectrum<float, 4>);
#if defined(MB_WITH_LLVM)
    MB_REGISTER("llvm_ad_rgb", dr::DiffArray<JitBackend::LLVM, float>, Color<dr::DiffArray<JitBackend::LLVM, float>, 3>);
#endif
#undef MB_REGISTER
}

NAMESPACE_END(mitsuba)
