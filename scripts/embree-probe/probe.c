/* Embree 3's nearest-hit rate on the primitives and rays that
 * benches/embree_dump.rs wrote to DIR/NAME.prims and DIR/NAME.rays, on one
 * thread (best of 5 passes), and the share of rays whose nearest hit (or
 * miss) agrees with the built-in BVH's within 1e-3 (relative).
 * Usage: probe DIR NAME (see run.sh). */
#include <embree3/rtcore.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

static FILE *open_in(const char *dir, const char *name, const char *ext) {
    char path[4096];
    snprintf(path, sizeof path, "%s/%s.%s", dir, name, ext);
    FILE *f = fopen(path, "rb");
    if (!f) { perror(path); exit(1); }
    return f;
}

int main(int argc, char **argv) {
    if (argc != 3) { fprintf(stderr, "usage: probe DIR NAME\n"); return 2; }
    /* Records: a kind byte (0 triangle vertex, 1 sphere), then 4 floats. */
    FILE *f = open_in(argv[1], argv[2], "prims");
    size_t cap = 1 << 16, nv = 0, ns = 0;
    float *tv = malloc(12 * cap), *sp = malloc(16 * cap);
    unsigned char kind;
    float c[4];
    while (fread(&kind, 1, 1, f) == 1 && fread(c, 4, 4, f) == 4) {
        if (nv == cap || ns == cap) {
            cap *= 2;
            tv = realloc(tv, 12 * cap);
            sp = realloc(sp, 16 * cap);
        }
        if (kind == 0) memcpy(&tv[3 * nv++], c, 12);
        else memcpy(&sp[4 * ns++], c, 16);
    }
    fclose(f);
    size_t nt = nv / 3;
    RTCDevice dev = rtcNewDevice("threads=1");
    RTCScene scene = rtcNewScene(dev);
    rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_HIGH);
    if (nt) {
        RTCGeometry g = rtcNewGeometry(dev, RTC_GEOMETRY_TYPE_TRIANGLE);
        float *v = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 12, nv);
        memcpy(v, tv, 12 * nv);
        unsigned *ix = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 12, nt);
        for (size_t i = 0; i < 3 * nt; i++) ix[i] = (unsigned)i;
        rtcCommitGeometry(g);
        rtcAttachGeometry(scene, g);
        rtcReleaseGeometry(g);
    }
    if (ns) {
        RTCGeometry g = rtcNewGeometry(dev, RTC_GEOMETRY_TYPE_SPHERE_POINT);
        float *v = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT4, 16, ns);
        memcpy(v, sp, 16 * ns);
        rtcCommitGeometry(g);
        rtcAttachGeometry(scene, g);
        rtcReleaseGeometry(g);
    }
    rtcCommitScene(scene);
    /* Rays: origin, direction, the built-in BVH's nearest t (-1: a miss). */
    f = open_in(argv[1], argv[2], "rays");
    fseek(f, 0, SEEK_END);
    size_t n = (size_t)ftell(f) / 28;
    rewind(f);
    float *r = malloc(28 * n), *t = malloc(4 * n);
    if (fread(r, 28, n, f) != n) { fprintf(stderr, "short ray file\n"); return 1; }
    double best = INFINITY;
    for (int pass = 0; pass < 5; pass++) {
        double t0 = now();
        struct RTCIntersectContext ctx;
        rtcInitIntersectContext(&ctx);
        for (size_t i = 0; i < n; i++) {
            const float *q = &r[7 * i];
            struct RTCRayHit rh = {0};
            rh.ray.org_x = q[0], rh.ray.org_y = q[1], rh.ray.org_z = q[2];
            rh.ray.dir_x = q[3], rh.ray.dir_y = q[4], rh.ray.dir_z = q[5];
            rh.ray.tfar = INFINITY, rh.ray.mask = ~0u;
            rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
            rtcIntersect1(scene, &ctx, &rh);
            t[i] = rh.hit.geomID == RTC_INVALID_GEOMETRY_ID ? -1.0f : rh.ray.tfar;
        }
        double dt = now() - t0;
        if (dt < best) best = dt;
    }
    size_t agree = 0;
    for (size_t i = 0; i < n; i++) {
        float a = t[i], b = r[7 * i + 6];
        agree += (a < 0 && b < 0) || (a >= 0 && b >= 0 && fabsf(a - b) <= 1e-3f * fmaxf(1.0f, b));
    }
    printf("%-16s %7zu triangles %2zu spheres  embree %6.2fM rays/s  same nearest hit %.4f\n",
           argv[2], nt, ns, n / best / 1e6, (double)agree / n);
    return 0;
}
