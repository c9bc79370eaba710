/* A minimal C co-simulation master that times one 1 ms communication step of the
 * packaged controller FMU: fmi2SetReal of the two inputs, fmi2DoStep, fmi2GetReal of
 * the six outputs, exactly what a master does per step. 10^6 steps per run, best of
 * 5 runs (the machine is shared, so the minimum is the figure least disturbed by
 * other work). Built and run by scripts/bench_fmu_c_host.sh.
 *
 * The FMI 2.0 types are declared here by hand (they are plain C types in
 * fmi2TypesPlatform.h) so that the host needs nothing but a C compiler and libdl.
 *
 * usage: fmu_step_host LIBRARY.so GUID [steps] [runs]
 */
#define _POSIX_C_SOURCE 199309L
#define PI 3.14159265358979323846
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Boolean;
typedef const char *fmi2String;
typedef int fmi2Status; /* fmi2OK = 0 */
typedef int fmi2Type;   /* fmi2CoSimulation = 1 */

typedef struct {
    void (*logger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

typedef fmi2Component (*Instantiate)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                     const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
typedef fmi2Status (*SetupExperiment)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real,
                                      fmi2Boolean, fmi2Real);
typedef fmi2Status (*ModeChange)(fmi2Component);
typedef fmi2Status (*SetReal)(fmi2Component, const fmi2ValueReference *, size_t,
                              const fmi2Real *);
typedef fmi2Status (*GetReal)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Real *);
typedef fmi2Status (*DoStep)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
typedef void (*FreeInstance)(fmi2Component);

static void *symbol(void *lib, const char *name) {
    void *f = dlsym(lib, name);
    if (!f) {
        fprintf(stderr, "missing symbol %s: %s\n", name, dlerror());
        exit(2);
    }
    return f;
}

static double clock_s(clockid_t id) {
    struct timespec ts;
    clock_gettime(id, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

#define PERIOD 1000 /* input samples: one period of a 1 Hz sine at 1 ms */

int main(int argc, char **argv) {
    if (argc < 3) {
        fprintf(stderr, "usage: %s LIBRARY.so GUID [steps] [runs]\n", argv[0]);
        return 2;
    }
    long steps = argc > 3 ? atol(argv[3]) : 1000000;
    int runs = argc > 4 ? atoi(argv[4]) : 5;
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen %s: %s\n", argv[1], dlerror());
        return 2;
    }
    Instantiate instantiate = (Instantiate)symbol(lib, "fmi2Instantiate");
    SetupExperiment setup = (SetupExperiment)symbol(lib, "fmi2SetupExperiment");
    ModeChange enter = (ModeChange)symbol(lib, "fmi2EnterInitializationMode");
    ModeChange exit_init = (ModeChange)symbol(lib, "fmi2ExitInitializationMode");
    SetReal set_real = (SetReal)symbol(lib, "fmi2SetReal");
    GetReal get_real = (GetReal)symbol(lib, "fmi2GetReal");
    DoStep do_step = (DoStep)symbol(lib, "fmi2DoStep");
    FreeInstance free_instance = (FreeInstance)symbol(lib, "fmi2FreeInstance");

    /* The elbow angle moves (0.05 rad at 1 Hz around 88 degrees, the reference held),
     * so the delay interpolates and the filters work; precomputed so that sin() is not
     * timed. */
    const double theta0 = 88.0 * PI / 180.0, h = 1e-3;
    static double angle[PERIOD];
    for (int i = 0; i < PERIOD; i++) angle[i] = theta0 + 0.05 * sin(2.0 * PI * i * h);

    const fmi2ValueReference in_vr[2] = {0, 1};
    const fmi2ValueReference out_vr[6] = {2, 3, 4, 5, 6, 7};
    double best = INFINITY, best_cpu = INFINITY, checksum = 0.0;
    for (int run = 0; run < runs; run++) {
        fmi2CallbackFunctions cb = {0};
        fmi2Component c = instantiate("c_host", 1, argv[2], NULL, &cb, 0, 0);
        if (!c) {
            fprintf(stderr, "fmi2Instantiate failed (wrong GUID?)\n");
            return 1;
        }
        if (setup(c, 0, 0.0, 0.0, 0, 0.0) || enter(c) || exit_init(c)) {
            fprintf(stderr, "initialization failed\n");
            return 1;
        }
        double out[6], in[2];
        in[1] = theta0;
        double t0 = clock_s(CLOCK_MONOTONIC), c0 = clock_s(CLOCK_THREAD_CPUTIME_ID);
        for (long k = 0; k < steps; k++) {
            in[0] = angle[k % PERIOD];
            /* t = k*h, as a master without drift computes it. */
            fmi2Status s = set_real(c, in_vr, 2, in) | do_step(c, (double)k * h, h, 1) |
                           get_real(c, out_vr, 6, out);
            if (s != 0) {
                fprintf(stderr, "step %ld failed (status %d)\n", k, s);
                return 1;
            }
            checksum += out[0];
        }
        double cpu = (clock_s(CLOCK_THREAD_CPUTIME_ID) - c0) / (double)steps * 1e9;
        double ns = (clock_s(CLOCK_MONOTONIC) - t0) / (double)steps * 1e9;
        printf("run %d: %.1f ns per step (wall), %.1f ns (thread CPU)\n", run + 1, ns, cpu);
        if (ns < best) best = ns;
        if (cpu < best_cpu) best_cpu = cpu;
        free_instance(c);
    }
    printf("best of %d: %.1f ns per step wall, %.1f ns thread CPU "
           "(SetReal 2 + DoStep 1 ms + GetReal 6), checksum %.17g\n",
           runs, best, best_cpu, checksum);
    return 0;
}
