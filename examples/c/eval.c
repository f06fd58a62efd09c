/* The multibounce C API from C: make a BSDF, evaluate, sample, handle an error.
 *
 *   cargo build --release -p multibounce-capi
 *   cc examples/c/eval.c -I crates/multibounce-capi/include \
 *      target/release/libmultibounce_capi.a -lm -lpthread -ldl -o mb_eval
 *   ./mb_eval
 *
 * Prints one line per result as "name value..." (the CI compares them with the CLI).
 */
#include <math.h>
#include <stdio.h>
#include "multibounce.h"

static MbVec3 direction(float theta_deg, float phi_deg) {
    float t = theta_deg * 3.14159265f / 180.0f, p = phi_deg * 3.14159265f / 180.0f;
    MbVec3 w = {sinf(t) * cosf(p), sinf(t) * sinf(p), cosf(t)};
    return w;
}

int main(void) {
    char err[256];
    MbBsdf *single = NULL, *cui = NULL, *bad = NULL;
    if (mb_bsdf_new("single", "ggx", 0.5f, 0.5f, "Au", 10, &single, err, sizeof err) != MB_OK) {
        fprintf(stderr, "error: %s\n", err);
        return 1;
    }
    if (mb_bsdf_new("cui2023", "ggx", 0.5f, 0.5f, "Au", 10, &cui, err, sizeof err) != MB_OK) {
        fprintf(stderr, "error: %s\n", err);
        return 1;
    }
    MbVec3 wi = direction(30.0f, 0.0f), wo = direction(60.0f, 180.0f);
    /* single is deterministic: one evaluation. */
    MbVec3 f = mb_bsdf_eval(single, wi, wo, MB_RADIANCE, 1, 0);
    printf("single_f %.7g %.7g %.7g\n", f.x, f.y, f.z);
    printf("single_pdf %.7g\n", mb_bsdf_pdf(single, wi, wo));
    /* cui2023 is stochastic: the mean of independent evaluations, one stream each. */
    double sum = 0.0, sum2 = 0.0;
    const int n = 20000;
    for (int i = 0; i < n; i++) {
        double v = mb_bsdf_eval(cui, wi, wo, MB_RADIANCE, 1, (uint64_t)i).y;
        sum += v;
        sum2 += v * v;
    }
    double mean = sum / n, se = sqrt((sum2 / n - mean * mean) / n);
    printf("cui2023_f_green_mean %.7g %.7g\n", mean, se);
    MbSample s;
    int code = mb_bsdf_sample(cui, wi, 0.5f, 0.25f, 0.75f, MB_RADIANCE, 1, 0, &s);
    printf("cui2023_sample %d %.5f %.5f %.5f %.5f\n", code, s.wo.x, s.wo.y, s.wo.z, s.weight.y);
    /* A bad value is an error code and a message, not a crash. */
    code = mb_bsdf_new("cook", "ggx", 0.5f, 0.5f, "Au", 10, &bad, err, sizeof err);
    printf("bad_model %d %s\n", code, err);
    mb_bsdf_free(single);
    mb_bsdf_free(cui);
    mb_bsdf_free(bad);
    printf("version %s\n", mb_version());
    return 0;
}
