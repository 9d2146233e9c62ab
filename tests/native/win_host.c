/* tests/native/win_host.c: a win64 host (built with MinGW-w64, run under wine) for the FMUs' win64 binary.

   win_host.exe (DLL URI GUID)...
   for each DLL: loads it, looks up every FMI 2.0 co-simulation function, calls fmi2Instantiate; prints
   "dll <path>", "exports <found> of <expected>", each missing name, "instance" or "NULL"; then "ok".  Logged messages
   go to stdout as "[log status=N] message". */
#include <stdio.h>
#include <stdlib.h>
#include <windows.h>

typedef struct {
    void (*logger)(void *, const char *, int, const char *, const char *, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, int);
    void *componentEnvironment;
} Callbacks;

static void logger(void *env, const char *name, int status, const char *cat, const char *msg, ...)
{
    (void)env; (void)name; (void)cat;
    printf("[log status=%d] %s\n", status, msg);
}

static const char *FUNCTIONS[] = {
    "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate", "fmi2FreeInstance",
    "fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2Terminate",
    "fmi2Reset", "fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal",
    "fmi2SetInteger", "fmi2SetBoolean", "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate",
    "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives",
    "fmi2DoStep", "fmi2CancelStep", "fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus", "fmi2GetStringStatus"};

int main(int argc, char **argv)
{
    if (argc < 4)
        return 2;
    for (int a = 1; a + 2 < argc; a += 3) {
        printf("dll %s\n", argv[a]);
        HMODULE dll = LoadLibraryA(argv[a]);
        if (!dll) {
            printf("LoadLibrary failed: %lu\n", (unsigned long)GetLastError());
            continue;
        }
        int n = (int)(sizeof FUNCTIONS / sizeof FUNCTIONS[0]), found = 0;
        for (int i = 0; i < n; ++i) {
            if (GetProcAddress(dll, FUNCTIONS[i]))
                ++found;
            else
                printf("missing %s\n", FUNCTIONS[i]);
        }
        printf("exports %d of %d\n", found, n);
        typedef void *(*Inst)(const char *, int, const char *, const char *, const Callbacks *, int, int);
        typedef void (*Free)(void *);
        Inst inst = (Inst)(void *)GetProcAddress(dll, "fmi2Instantiate");
        Free freeInst = (Free)(void *)GetProcAddress(dll, "fmi2FreeInstance");
        Callbacks cb = {logger, calloc, free, NULL, NULL};
        void *c = inst ? inst("win", 1, argv[a + 2], argv[a + 1], &cb, 0, 0) : NULL;
        printf("%s\n", c ? "instance" : "NULL");
        if (c && freeInst)
            freeInst(c);
        FreeLibrary(dll);
    }
    printf("ok\n");
    fflush(stdout);
    return 0;
}
