/* The bake's shadow rays traced by Embree from C: embree.py's measurement without Python's
 * per-ray loop (embreex fills one RTCRay per call in Cython, ~20 ns a ray here), so that the
 * figure is Embree's own.
 *
 * Reads a dump of benches/rays.rs (RELIGHT_DUMP_RAYS, described in that bench's module
 * doc): rays.npy, static_triangles.npy, static_blocked.npy. Builds one scene of the static
 * triangles (with `all`: and the toggleable ones, checked against any_blocked.npy) (Embree 3
 * API; Debian's libembree-dev; `robust`: RTC_SCENE_FLAG_ROBUST) and times rtcOccluded1 per
 * ray, tnear 0,
 * tfar = the ray's tmax, over the whole set: best of REPS passes, on 1 thread, then on
 * THREADS threads (the set cut into that many contiguous shares, started together; all
 * rays over the slowest share's time). Checks each answer against relight's first.
 *
 *   apt-get install libembree-dev
 *   cc -O2 -o /tmp/embree_occluded benches/rays/embree_occluded.c -lembree3 -lpthread
 *   /tmp/embree_occluded DIR/cornell_area [REPS [THREADS [robust] [all]]]
 *
 * EMBREE_CONFIG, if set, is the device's configuration (verbose=1 prints the ISA chosen).
 * Not part of cargo test or .ci/run. */

#include <embree3/rtcore.h>
#include <math.h>
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

/* One .npy file's data (format 1.x, little-endian, C order): its bytes past the header. */
static void *load_npy(const char *folder, const char *name, size_t *bytes) {
    char path[4096];
    snprintf(path, sizeof path, "%s/%s", folder, name);
    FILE *file = fopen(path, "rb");
    if (!file) {
        fprintf(stderr, "%s: cannot open\n", path);
        exit(1);
    }
    unsigned char start[10];
    if (fread(start, 1, 10, file) != 10 || memcmp(start, "\x93NUMPY\x01", 7) != 0) {
        fprintf(stderr, "%s: not a .npy file of format 1\n", path);
        exit(1);
    }
    long header = start[8] | (start[9] << 8);
    fseek(file, 0, SEEK_END);
    long size = ftell(file) - 10 - header;
    fseek(file, 10 + header, SEEK_SET);
    void *data = malloc(size > 0 ? (size_t)size : 1);
    if (!data || fread(data, 1, (size_t)size, file) != (size_t)size) {
        fprintf(stderr, "%s: cannot read\n", path);
        exit(1);
    }
    fclose(file);
    *bytes = (size_t)size;
    return data;
}

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + t.tv_nsec * 1e-9;
}

static RTCScene scene;
static const float *rays; /* 8 floats a ray: origin, direction, tmin, tmax */

/* Traces rays [begin, end); blocked[i] set where it is blocked (if blocked is not NULL);
 * returns the count blocked. */
static size_t trace(size_t begin, size_t end, unsigned char *blocked) {
    struct RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    size_t count = 0;
    for (size_t i = begin; i < end; i++) {
        const float *r = rays + 8 * i;
        struct RTCRay ray;
        ray.org_x = r[0], ray.org_y = r[1], ray.org_z = r[2], ray.tnear = r[6];
        ray.dir_x = r[3], ray.dir_y = r[4], ray.dir_z = r[5], ray.time = 0.0f;
        ray.tfar = r[7], ray.mask = 0xFFFFFFFFu, ray.id = 0, ray.flags = 0;
        rtcOccluded1(scene, &context, &ray);
        int hit = ray.tfar == -INFINITY;
        count += hit;
        if (blocked) blocked[i] = (unsigned char)hit;
    }
    return count;
}

struct share {
    size_t begin, end, blocked;
    int reps;
    double *seconds; /* per repetition */
    pthread_barrier_t *barrier;
};

static void *run_share(void *argument) {
    struct share *share = argument;
    for (int rep = 0; rep < share->reps; rep++) {
        pthread_barrier_wait(share->barrier);
        double start = now();
        share->blocked = trace(share->begin, share->end, NULL);
        share->seconds[rep] = now() - start;
    }
    return NULL;
}

static int compare_doubles(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* Rays per second of `threads` threads on contiguous shares: the best repetition's and the
 * median one's (in `median`). */
static double rate(size_t n, int threads, int reps, double *median) {
    pthread_t ids[64];
    struct share shares[64];
    double seconds[64][64];
    pthread_barrier_t barrier;
    pthread_barrier_init(&barrier, NULL, (unsigned)threads);
    for (int t = 0; t < threads; t++) {
        shares[t] = (struct share){n * t / threads, n * (t + 1) / threads, 0, reps, seconds[t],
                                   &barrier};
        pthread_create(&ids[t], NULL, run_share, &shares[t]);
    }
    for (int t = 0; t < threads; t++) pthread_join(ids[t], NULL);
    pthread_barrier_destroy(&barrier);
    double slowest[64];
    for (int rep = 0; rep < reps; rep++) {
        slowest[rep] = 0.0;
        for (int t = 0; t < threads; t++) slowest[rep] = fmax(slowest[rep], seconds[t][rep]);
    }
    qsort(slowest, (size_t)reps, sizeof(double), compare_doubles);
    *median = n / slowest[reps / 2];
    return n / slowest[0];
}

int main(int argc, char **argv) {
    if (argc < 2) {
        fprintf(stderr, "usage: %s DUMP/SCENE [REPS [THREADS [robust] [all]]]\n", argv[0]);
        return 2;
    }
    const char *folder = argv[1];
    int reps = argc > 2 ? atoi(argv[2]) : 7;
    int threads = argc > 3 ? atoi(argv[3]) : 2;
    int robust = 0, all = 0;
    for (int i = 4; i < argc; i++) {
        if (strcmp(argv[i], "robust") == 0) {
            robust = 1;
        } else if (strcmp(argv[i], "all") == 0) {
            all = 1;
        } else {
            fprintf(stderr, "%s: neither robust nor all\n", argv[i]);
            return 2;
        }
    }
    if (reps < 1 || reps > 64 || threads < 1 || threads > 64) {
        fprintf(stderr, "REPS and THREADS: 1 to 64\n");
        return 2;
    }
    size_t ray_bytes, triangle_bytes, answer_bytes;
    rays = load_npy(folder, "rays.npy", &ray_bytes);
    float *triangles = load_npy(folder, "static_triangles.npy", &triangle_bytes);
    const unsigned char *relight =
        load_npy(folder, all ? "any_blocked.npy" : "static_blocked.npy", &answer_bytes);
    if (all) {
        size_t toggleable_bytes;
        float *toggleable = load_npy(folder, "toggleable_triangles.npy", &toggleable_bytes);
        triangles = realloc(triangles, triangle_bytes + toggleable_bytes + 1);
        if (!triangles) return 1;
        memcpy((char *)triangles + triangle_bytes, toggleable, toggleable_bytes);
        triangle_bytes += toggleable_bytes;
        free(toggleable);
    }
    size_t n = ray_bytes / (8 * sizeof(float)), t = triangle_bytes / (9 * sizeof(float));
    if (answer_bytes != n) {
        fprintf(stderr, "%s: %zu rays but %zu answers\n", folder, n, answer_bytes);
        return 1;
    }

    RTCDevice device = rtcNewDevice(getenv("EMBREE_CONFIG")); /* e.g. verbose=1 */
    scene = rtcNewScene(device);
    rtcSetSceneFlags(scene, robust ? RTC_SCENE_FLAG_ROBUST : RTC_SCENE_FLAG_NONE);
    RTCGeometry geometry = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
    float *vertices = rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0,
                                              RTC_FORMAT_FLOAT3, 3 * sizeof(float), 3 * t);
    unsigned *indices = rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0,
                                                RTC_FORMAT_UINT3, 3 * sizeof(unsigned), t);
    memcpy(vertices, triangles, 9 * t * sizeof(float));
    for (unsigned i = 0; i < 3 * t; i++) indices[i] = i;
    rtcCommitGeometry(geometry);
    rtcAttachGeometry(scene, geometry);
    rtcReleaseGeometry(geometry);
    rtcCommitScene(scene);

    unsigned char *blocked = malloc(n);
    size_t count = trace(0, n, blocked);
    size_t only_embree = 0, only_relight = 0;
    for (size_t i = 0; i < n; i++) {
        only_embree += blocked[i] && !relight[i];
        only_relight += !blocked[i] && relight[i];
    }
    double loads[3] = {0};
    FILE *loadavg = fopen("/proc/loadavg", "r");
    if (loadavg) {
        if (fscanf(loadavg, "%lf %lf %lf", &loads[0], &loads[1], &loads[2]) != 3) loads[0] = -1;
        fclose(loadavg);
    }
    printf("%s: %zu rays, %zu %s triangles, robust=%d; load average %.2f %.2f %.2f\n", folder,
           n, t, all ? "static and toggleable" : "static", robust, loads[0], loads[1], loads[2]);
    printf("%zu blocked; answers differ from relight's on %zu rays (%zu blocked only for "
           "Embree, %zu only for relight); agreement %.7f\n",
           count, only_embree + only_relight, only_embree, only_relight,
           1.0 - (double)(only_embree + only_relight) / n);
    double median, best = rate(n, 1, reps, &median);
    printf("1 thread: %.2f M rays/s (best of %d; median %.2f)\n", best / 1e6, reps, median / 1e6);
    if (threads > 1) {
        best = rate(n, threads, reps, &median);
        printf("%d threads: %.2f M rays/s (best of %d; median %.2f)\n", threads, best / 1e6, reps,
               median / 1e6);
    }
    rtcReleaseScene(scene);
    rtcReleaseDevice(device);
    return 0;
}
