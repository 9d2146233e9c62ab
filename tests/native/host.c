/* tests/native/host.c: a host that is not Python (dlopen + the FMI 2.0 C API), for tests/test_native.py.

   host run SO URI GUID VR STEPS [VR_IN VALUE]
                                   instantiate, initialize, STEPS doSteps (setting Real VR_IN to VALUE
                                   before each) reading Real VR, terminate, free, dlclose; prints the
                                   libpython files mapped into the process, "last <VR's last value>", "ok"
   host instantiate SO URI GUID    fmi2Instantiate alone: prints "instance" or "NULL"
   host handles SO URI GUID [SO2 URI2 GUID2]
                                   misuse of instance handles; prints "<what> <status>" per call, then
                                   "survived"
   Every message the FMU logs goes to stderr as "[log status=N] message" (formatted: FMI's message is a
   printf format). */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct {
    void (*logger)(void *, const char *, int, const char *, const char *, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, int);
    void *componentEnvironment;
} Callbacks;

typedef struct {
    void *so;
    void *(*inst)(const char *, int, const char *, const char *, const Callbacks *, int, int);
    int (*setup)(void *, int, double, double, int, double);
    int (*enter)(void *);
    int (*leave)(void *);
    int (*getReal)(void *, const unsigned *, size_t, double *);
    int (*setReal)(void *, const unsigned *, size_t, const double *);
    int (*doStep)(void *, double, double, int);
    int (*term)(void *);
    void (*freeInst)(void *);
} Fmu;

static void logger(void *env, const char *name, int status, const char *cat, const char *msg, ...)
{
    (void)env; (void)name; (void)cat;
    va_list ap; /* FMI 2.0: the message is a printf format */
    va_start(ap, msg);
    fprintf(stderr, "[log status=%d] ", status);
    vfprintf(stderr, msg, ap);
    fprintf(stderr, "\n");
    va_end(ap);
}

static Callbacks cb = {logger, calloc, free, NULL, NULL};

static int load(Fmu *f, const char *path)
{
    f->so = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!f->so) {
        fprintf(stderr, "dlopen: %s\n", dlerror());
        return 0;
    }
    *(void **)&f->inst = dlsym(f->so, "fmi2Instantiate");
    *(void **)&f->setup = dlsym(f->so, "fmi2SetupExperiment");
    *(void **)&f->enter = dlsym(f->so, "fmi2EnterInitializationMode");
    *(void **)&f->leave = dlsym(f->so, "fmi2ExitInitializationMode");
    *(void **)&f->getReal = dlsym(f->so, "fmi2GetReal");
    *(void **)&f->setReal = dlsym(f->so, "fmi2SetReal");
    *(void **)&f->doStep = dlsym(f->so, "fmi2DoStep");
    *(void **)&f->term = dlsym(f->so, "fmi2Terminate");
    *(void **)&f->freeInst = dlsym(f->so, "fmi2FreeInstance");
    return f->inst && f->doStep && f->freeInst;
}

static void print_libpython(void)
{
    FILE *maps = fopen("/proc/self/maps", "r");
    char line[8192], seen[16][4096];
    int n = 0;
    while (maps && fgets(line, sizeof line, maps)) {
        char *p = strchr(line, '/');
        if (!p || !strstr(p, "libpython"))
            continue;
        p[strcspn(p, "\n")] = 0;
        int dup = 0;
        for (int i = 0; i < n; ++i)
            dup |= strcmp(seen[i], p) == 0;
        if (!dup && n < 16) {
            snprintf(seen[n++], sizeof seen[0], "%s", p);
            printf("libpython %s\n", p);
        }
    }
    if (maps)
        fclose(maps);
}

int main(int argc, char **argv)
{
    Fmu a, b;
    if (argc < 5 || !load(&a, argv[2]))
        return 3;
    const char *mode = argv[1], *uri = argv[3], *guid = argv[4];
    double h = 0.0025;
    if (strcmp(mode, "instantiate") == 0) {
        void *c = a.inst("host", 1, guid, uri, &cb, 0, 0);
        printf("%s\n", c ? "instance" : "NULL");
        if (c)
            a.freeInst(c);
        return 0;
    }
    if (strcmp(mode, "run") == 0 && argc >= 7) {
        unsigned vr = (unsigned)atoi(argv[5]), vr_in = argc >= 9 ? (unsigned)atoi(argv[7]) : 0;
        int steps = atoi(argv[6]);
        double in = argc >= 9 ? atof(argv[8]) : 0.0;
        void *c = a.inst("host", 1, guid, uri, &cb, 0, 0);
        if (!c) {
            fprintf(stderr, "fmi2Instantiate failed\n");
            return 4;
        }
        double y = 0;
        if (a.setup(c, 0, 0.0, 0.0, 0, 0.0) || a.enter(c) || a.leave(c)) {
            fprintf(stderr, "initialization failed\n");
            return 5;
        }
        for (int k = 0; k < steps; ++k)
            if ((argc >= 9 && a.setReal(c, &vr_in, 1, &in)) || a.doStep(c, k * h, h, 1) || a.getReal(c, &vr, 1, &y) ||
                !isfinite(y)) {
                fprintf(stderr, "step %d failed\n", k);
                return 6;
            }
        if (a.term(c))
            return 7;
        a.freeInst(c);
        print_libpython();
        dlclose(a.so);
        printf("last %.17g\nok\n", y);
        return 0;
    }
    if (strcmp(mode, "handles") == 0) {
        void *c = a.inst("first", 1, guid, uri, &cb, 0, 0);
        if (!c)
            return 4;
        printf("null %d\n", a.doStep(NULL, 0.0, h, 1));
        printf("made-up %d\n", a.doStep((void *)(size_t)0x1234, 0.0, h, 1));
        a.freeInst(c);
        printf("freed %d\n", a.doStep(c, 0.0, h, 1));
        a.freeInst(c); /* twice */
        printf("double-free survived\n");
        void *d = a.inst("second", 1, guid, uri, &cb, 0, 0);
        printf("reused %d\n", d == c);
        printf("stale-while-another-lives %d\n", a.doStep(c, 0.0, h, 1));
        if (argc >= 8 && load(&b, argv[5])) {
            void *e = b.inst("other", 1, argv[7], argv[6], &cb, 0, 0);
            printf("other-fmus-handle %d\n", a.doStep(e, 0.0, h, 1));
            if (e)
                b.freeInst(e);
        }
        a.freeInst(d);
        printf("survived\n");
        return 0;
    }
    return 2;
}
