/* The Embree 3 anchor for the renderer's traversal (issue 16): the mesh and rays that
 * `cargo bench -p multibounce-render --bench traversal -- --export DIR` writes, shot with
 * rtcIntersect1 one ray at a time on one thread (the renderer's own use: one ray per
 * call, no packets or streams), best of three passes.
 *
 *   apt-get install libembree-dev
 *   gcc -O2 -o embree_traversal benches/speed/embree_traversal.c -lembree3
 *   ./embree_traversal DIR
 *
 * Written for this project from Embree's public API documentation. */
#include <embree3/rtcore.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static FILE *open_in(const char *dir, const char *name) {
    char path[4096];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    FILE *f = fopen(path, "rb");
    if (!f) {
        fprintf(stderr, "embree_traversal: cannot open %s\n", path);
        exit(1);
    }
    return f;
}

static void must(size_t got, size_t want, const char *what) {
    if (got != want) {
        fprintf(stderr, "embree_traversal: %s is truncated\n", what);
        exit(1);
    }
}

int main(int argc, char **argv) {
    if (argc != 2) {
        fprintf(stderr, "usage: embree_traversal DIR (the folder the traversal bench exported)\n");
        return 2;
    }
    FILE *ply = open_in(argv[1], "mesh.ply");
    char line[256];
    unsigned nv = 0, nf = 0;
    while (fgets(line, sizeof line, ply)) {
        sscanf(line, "element vertex %u", &nv);
        sscanf(line, "element face %u", &nf);
        if (strncmp(line, "end_header", 10) == 0) break;
    }
    RTCDevice dev = rtcNewDevice("threads=1");
    RTCScene scene = rtcNewScene(dev);
    RTCGeometry g = rtcNewGeometry(dev, RTC_GEOMETRY_TYPE_TRIANGLE);
    float *vb = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), nv);
    unsigned *ib = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), nf);
    must(fread(vb, sizeof(float), 3 * (size_t)nv, ply), 3 * (size_t)nv, "mesh.ply");
    for (unsigned i = 0; i < nf; i++) {
        unsigned char n;
        int32_t idx[3];
        must(fread(&n, 1, 1, ply), 1, "mesh.ply");
        must(fread(idx, sizeof(int32_t), 3, ply), 3, "mesh.ply");
        for (int k = 0; k < 3; k++) ib[3 * i + k] = (unsigned)idx[k];
    }
    fclose(ply);
    rtcCommitGeometry(g);
    rtcAttachGeometry(scene, g);
    rtcReleaseGeometry(g);
    double t0 = now();
    rtcCommitScene(scene);
    printf("%u triangles, %u vertices; Embree BVH build %.2f s (one thread)\n", nf, nv, now() - t0);

    const char *sets[2] = {"primary.bin", "secondary.bin"};
    for (int s = 0; s < 2; s++) {
        FILE *f = open_in(argv[1], sets[s]);
        uint32_t n;
        must(fread(&n, 4, 1, f), 1, sets[s]);
        float *rays = malloc(6 * sizeof(float) * (size_t)n);
        must(fread(rays, sizeof(float), 6 * (size_t)n, f), 6 * (size_t)n, sets[s]);
        fclose(f);
        double best = 1e30, sum_t = 0.0;
        unsigned long hits = 0;
        for (int pass = 0; pass < 3; pass++) {
            struct RTCIntersectContext ctx;
            rtcInitIntersectContext(&ctx);
            double start = now(), st = 0.0;
            unsigned long h = 0;
            for (uint32_t i = 0; i < n; i++) {
                const float *r = rays + 6 * (size_t)i;
                struct RTCRayHit rh;
                rh.ray.org_x = r[0];
                rh.ray.org_y = r[1];
                rh.ray.org_z = r[2];
                rh.ray.dir_x = r[3];
                rh.ray.dir_y = r[4];
                rh.ray.dir_z = r[5];
                rh.ray.tnear = 0.0f;
                rh.ray.tfar = INFINITY;
                rh.ray.mask = 0xFFFFFFFFu;
                rh.ray.flags = 0;
                rh.ray.time = 0.0f;
                rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
                rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
                rtcIntersect1(scene, &ctx, &rh);
                if (rh.hit.geomID != RTC_INVALID_GEOMETRY_ID) {
                    h++;
                    st += rh.ray.tfar;
                }
            }
            double secs = now() - start;
            if (secs < best) best = secs;
            hits = h;
            sum_t = st;
        }
        printf("%s: %u rays, %lu hits (mean t %.6f), %.2f M rays/s on one thread\n", sets[s] + 0, n, hits,
               hits ? sum_t / (double)hits : 0.0, (double)n / best / 1e6);
        free(rays);
    }
    rtcReleaseScene(scene);
    rtcReleaseDevice(dev);
    return 0;
}
