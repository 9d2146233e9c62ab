/* fmi2_status_shim.c: the FMU's binaries/linux64/<id>.so in front of pythonfmu 0.7's generic binary.

   `pztsim build` compiles this file into binaries/linux64/<id>.so and renames pythonfmu's own binary to
   binaries/linux64/<id>.pythonfmu.so, next to it.  Every FMI call is forwarded to pythonfmu; the shim adds
   what pythonfmu 0.7 cannot do (docs/other_tools.md, "pythonfmu 0.7 defects"):

   - fmi2Error.  pythonfmu maps every Python exception to fmi2Fatal (and then over-releases the slave), and
     a Python return value to fmi2OK (or fmi2Discard from do_step returning False): there is no way to
     return fmi2Error from Python.  The slave (fmu_common/facade.py) never raises for a recoverable
     problem: it logs the reason with status error and returns.  The shim watches the log messages of
     each call and returns the worst status logged during it when that is worse than pythonfmu's
     (discard or error).
   - After fmi2Fatal the shim refuses every further call on that instance with fmi2Error and does not
     pass fmi2FreeInstance on (pythonfmu would release its Python objects a second time: a crash).
   - FMU states: fmi2SetFMUstate/fmi2FreeFMUstate of a state this instance did not hand out (or already
     freed) is fmi2Error instead of a use of freed memory; fmi2FreeFMUstate sets *state = NULL.
   - Log messages are passed to the host's logger with every '%' doubled (pythonfmu passes the message as
     the printf format of FMI's logger: a '%' in it is undefined behaviour in a C host); status warning
     and worse always, ok/info messages only with loggingOn.
   - Calls with a NULL instance, model exchange and state serialization (not offered) are refused with
     fmi2Error and a message.
   - pythonfmu's exit-time write into freed memory is avoided (see at_exit below).

   Plain C99 + dlfcn, no FMI headers needed (the types are the FMI 2.0 ones, declared below). */

#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;
typedef int fmi2Status; /* fmi2OK 0, fmi2Warning 1, fmi2Discard 2, fmi2Error 3, fmi2Fatal 4, fmi2Pending 5 */
typedef int fmi2Type;   /* fmi2ModelExchange 0, fmi2CoSimulation 1 */
typedef int fmi2StatusKind;
enum { OK = 0, WARNING = 1, DISCARD = 2, ERROR = 3, FATAL = 4 };

typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
typedef struct {
    fmi2CallbackLogger logger;
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

#define EXPORT __attribute__((visibility("default")))
#define MAX_STATES 256

/* pythonfmu's functions, looked up once */
static struct {
    void *so;
    fmi2Component (*instantiate)(fmi2String, fmi2Type, fmi2String, fmi2String, const fmi2CallbackFunctions *,
                                 fmi2Boolean, fmi2Boolean);
    void (*freeInstance)(fmi2Component);
    fmi2Status (*setupExperiment)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
    fmi2Status (*enterInitializationMode)(fmi2Component);
    fmi2Status (*exitInitializationMode)(fmi2Component);
    fmi2Status (*terminate)(fmi2Component);
    fmi2Status (*reset)(fmi2Component);
    fmi2Status (*getReal)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Real *);
    fmi2Status (*getInteger)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Integer *);
    fmi2Status (*getBoolean)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Boolean *);
    fmi2Status (*getString)(fmi2Component, const fmi2ValueReference *, size_t, fmi2String *);
    fmi2Status (*setReal)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Real *);
    fmi2Status (*setInteger)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Integer *);
    fmi2Status (*setBoolean)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Boolean *);
    fmi2Status (*setString)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2String *);
    fmi2Status (*getFMUstate)(fmi2Component, fmi2FMUstate *);
    fmi2Status (*setFMUstate)(fmi2Component, fmi2FMUstate);
    fmi2Status (*freeFMUstate)(fmi2Component, fmi2FMUstate *);
    fmi2Status (*doStep)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
    fmi2Status (*getRealStatus)(fmi2Component, fmi2StatusKind, fmi2Real *);
    fmi2Status (*getBooleanStatus)(fmi2Component, fmi2StatusKind, fmi2Boolean *);
    void (*finalize)(void);
} core;

/* pythonfmu 0.7's exit-time teardown writes into freed memory: its static std::shared_ptr<PyState> is
   destroyed by a C++ exit-time destructor (the PyState and the shared_ptr's control block are freed),
   and then its ELF destructor onLibraryUnload() calls finalizePythonInterpreter(), which assigns nullptr
   to that destroyed shared_ptr: a decrement of the freed control block's use count.  The heap corruption
   this causes aborts the process at exit when the freed block sits in malloc's unsorted bin
   ("free(): corrupted unsorted chunks", "corrupted double-linked list").  Calling
   finalizePythonInterpreter() from an atexit handler registered after pythonfmu's binary is loaded runs
   it *before* that destructor (exit handlers run last-registered first): the PyState is released once,
   properly, and the later destructor and onLibraryUnload() find an empty shared_ptr.  The shim pins
   itself in memory (RTLD_NODELETE) so that the handler's code is still there at exit. */
static void at_exit(void)
{
    if (core.finalize)
        core.finalize();
}

typedef struct {
    fmi2Component inner;            /* pythonfmu's instance */
    fmi2CallbackFunctions host;     /* the host's callbacks (copied) */
    fmi2CallbackFunctions mine;     /* what pythonfmu gets: our logger, with this struct as environment */
    int loggingOn;
    int worst;                      /* worst status logged during the current call */
    int dead;                       /* pythonfmu returned fmi2Fatal */
    char name[256];
    fmi2FMUstate states[MAX_STATES];
    int nstates;
} Inst;

static void host_log(const fmi2CallbackFunctions *cb, const char *name, fmi2Status status, const char *category,
                     const char *message)
{
    /* FMI's message is a printf format; hosts that format it (C hosts) and hosts that do not (fmpy) both
       read it right when it holds no '%': each '%' is passed as "%%" */
    char text[4096];
    size_t j = 0;
    for (const char *p = message; *p && j + 2 < sizeof text; ++p) {
        if (*p == '%')
            text[j++] = '%';
        text[j++] = *p;
    }
    text[j] = 0;
    if (cb && cb->logger)
        cb->logger(cb->componentEnvironment, name, status, category ? category : "logAll", text);
}

static void shim_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                        fmi2String message, ...)
{
    Inst *in = (Inst *)env;
    if (!in)
        return;
    if (status >= DISCARD && status > in->worst)
        in->worst = status;
    if (status >= WARNING || in->loggingOn)
        host_log(&in->host, name ? name : in->name, status, category, message ? message : "");
}

static void shim_error(Inst *in, const char *fmt, ...)
{
    char text[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    if (in)
        host_log(&in->host, in->name, ERROR, "logStatusError", text);
}

static int load_core(const fmi2CallbackFunctions *cb, const char *name)
{
    if (core.so)
        return 1;
    Dl_info info;
    char path[4096];
    if (!dladdr((void *)&load_core, &info) || !info.dli_fname) {
        host_log(cb, name, ERROR, "logStatusError", "fmi2_status_shim: cannot find its own path (dladdr)");
        return 0;
    }
    size_t n = strlen(info.dli_fname);
    if (n < 3 || n + 16 > sizeof path || strcmp(info.dli_fname + n - 3, ".so") != 0) {
        host_log(cb, name, ERROR, "logStatusError", "fmi2_status_shim: unexpected binary name");
        return 0;
    }
    memcpy(path, info.dli_fname, n - 3);
    strcpy(path + n - 3, ".pythonfmu.so");
    void *so = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!so) {
        char text[4400];
        snprintf(text, sizeof text, "fmi2_status_shim: cannot load pythonfmu's binary: %s", dlerror());
        host_log(cb, name, ERROR, "logStatusError", text);
        return 0;
    }
#define LOOK(field, sym) *(void **)(&core.field) = dlsym(so, sym)
    LOOK(instantiate, "fmi2Instantiate");
    LOOK(freeInstance, "fmi2FreeInstance");
    LOOK(setupExperiment, "fmi2SetupExperiment");
    LOOK(enterInitializationMode, "fmi2EnterInitializationMode");
    LOOK(exitInitializationMode, "fmi2ExitInitializationMode");
    LOOK(terminate, "fmi2Terminate");
    LOOK(reset, "fmi2Reset");
    LOOK(getReal, "fmi2GetReal");
    LOOK(getInteger, "fmi2GetInteger");
    LOOK(getBoolean, "fmi2GetBoolean");
    LOOK(getString, "fmi2GetString");
    LOOK(setReal, "fmi2SetReal");
    LOOK(setInteger, "fmi2SetInteger");
    LOOK(setBoolean, "fmi2SetBoolean");
    LOOK(setString, "fmi2SetString");
    LOOK(getFMUstate, "fmi2GetFMUstate");
    LOOK(setFMUstate, "fmi2SetFMUstate");
    LOOK(freeFMUstate, "fmi2FreeFMUstate");
    LOOK(doStep, "fmi2DoStep");
    LOOK(getRealStatus, "fmi2GetRealStatus");
    LOOK(getBooleanStatus, "fmi2GetBooleanStatus");
#undef LOOK
    if (!core.instantiate || !core.doStep || !core.freeInstance) {
        host_log(cb, name, ERROR, "logStatusError", "fmi2_status_shim: pythonfmu's binary lacks FMI functions");
        return 0;
    }
    *(void **)(&core.finalize) = dlsym(so, "finalizePythonInterpreter");
    if (core.finalize && dlopen(info.dli_fname, RTLD_NOW | RTLD_NOLOAD | RTLD_NODELETE))
        atexit(at_exit);
    else
        core.finalize = NULL;
    core.so = so;
    return 1;
}

/* the status of a forwarded call: pythonfmu's, or the worst one the slave logged when that is worse */
static fmi2Status finish(Inst *in, fmi2Status s)
{
    if (s == FATAL)
        in->dead = 1;
    else if (in->worst > s)
        s = in->worst;
    return s;
}

#define ENTER(c, fn)                                                                                   \
    Inst *in = (Inst *)(c);                                                                            \
    if (!in)                                                                                           \
        return ERROR;                                                                                  \
    if (in->dead) {                                                                                    \
        shim_error(in, "%s: refused: this instance returned fmi2Fatal before; only fmi2FreeInstance "  \
                       "is allowed", fn);                                                              \
        return ERROR;                                                                                  \
    }                                                                                                  \
    in->worst = OK;

#define FORWARD(c, fn, field, args)                                                                    \
    {                                                                                                  \
        ENTER(c, fn)                                                                                   \
        if (!core.field) {                                                                             \
            shim_error(in, "%s: not provided by pythonfmu's binary", fn);                             \
            return ERROR;                                                                              \
        }                                                                                              \
        return finish(in, core.field args);                                                            \
    }

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                     fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                                     fmi2Boolean visible, fmi2Boolean loggingOn)
{
    const char *name = instanceName ? instanceName : "";
    if (fmuType != 1) {
        host_log(functions, name, ERROR, "logStatusError",
                 "fmi2Instantiate: this FMU is co-simulation only (fmuType = fmi2CoSimulation expected)");
        return NULL;
    }
    if (!fmuResourceLocation) {
        host_log(functions, name, ERROR, "logStatusError", "fmi2Instantiate: fmuResourceLocation is NULL");
        return NULL;
    }
    if (!load_core(functions, name))
        return NULL;
    Inst *in = (Inst *)calloc(1, sizeof(Inst));
    if (!in)
        return NULL;
    if (functions)
        in->host = *functions;
    in->mine = in->host;
    in->mine.logger = shim_logger;
    in->mine.componentEnvironment = in;
    in->loggingOn = loggingOn;
    snprintf(in->name, sizeof in->name, "%s", name);
    /* pythonfmu gets loggingOn = true always: the shim needs to see every message (it filters them) */
    in->inner = core.instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, &in->mine, visible, 1);
    if (!in->inner) {
        free(in);
        return NULL;
    }
    return in;
}

EXPORT void fmi2FreeInstance(fmi2Component c)
{
    Inst *in = (Inst *)c;
    if (!in)
        return;
    if (in->dead)
        return; /* pythonfmu already released the slave's Python objects: freeing again crashes; keep it */
    in->worst = OK;
    core.freeInstance(in->inner);
    free(in);
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                                      const fmi2String categories[])
{
    ENTER(c, "fmi2SetDebugLogging")
    (void)nCategories;
    (void)categories;
    in->loggingOn = loggingOn;
    return OK;
}

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                                      fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
FORWARD(c, "fmi2SetupExperiment", setupExperiment, (in->inner, toleranceDefined, tolerance, startTime,
                                                   stopTimeDefined, stopTime))

EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c)
FORWARD(c, "fmi2EnterInitializationMode", enterInitializationMode, (in->inner))

EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c)
FORWARD(c, "fmi2ExitInitializationMode", exitInitializationMode, (in->inner))

EXPORT fmi2Status fmi2Terminate(fmi2Component c)
FORWARD(c, "fmi2Terminate", terminate, (in->inner))

EXPORT fmi2Status fmi2Reset(fmi2Component c)
FORWARD(c, "fmi2Reset", reset, (in->inner))

EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
FORWARD(c, "fmi2GetReal", getReal, (in->inner, vr, nvr, value))

EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
FORWARD(c, "fmi2GetInteger", getInteger, (in->inner, vr, nvr, value))

EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
FORWARD(c, "fmi2GetBoolean", getBoolean, (in->inner, vr, nvr, value))

EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
FORWARD(c, "fmi2GetString", getString, (in->inner, vr, nvr, value))

EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
FORWARD(c, "fmi2SetReal", setReal, (in->inner, vr, nvr, value))

EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                 const fmi2Integer value[])
FORWARD(c, "fmi2SetInteger", setInteger, (in->inner, vr, nvr, value))

EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                 const fmi2Boolean value[])
FORWARD(c, "fmi2SetBoolean", setBoolean, (in->inner, vr, nvr, value))

EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
FORWARD(c, "fmi2SetString", setString, (in->inner, vr, nvr, value))

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                             fmi2Boolean noSetFMUStatePriorToCurrentPoint)
FORWARD(c, "fmi2DoStep", doStep, (in->inner, currentCommunicationPoint, communicationStepSize,
                                noSetFMUStatePriorToCurrentPoint))

EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, fmi2StatusKind s, fmi2Real *value)
FORWARD(c, "fmi2GetRealStatus", getRealStatus, (in->inner, s, value))

EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, fmi2StatusKind s, fmi2Boolean *value)
FORWARD(c, "fmi2GetBooleanStatus", getBooleanStatus, (in->inner, s, value))

static int find_state(Inst *in, fmi2FMUstate s)
{
    for (int i = 0; i < in->nstates; ++i)
        if (in->states[i] == s)
            return i;
    return -1;
}

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    ENTER(c, "fmi2GetFMUstate")
    if (!state) {
        shim_error(in, "fmi2GetFMUstate: state is NULL");
        return ERROR;
    }
    if (*state && find_state(in, *state) >= 0) { /* FMI: overwrite a state given back in *state */
        fmi2Status s = fmi2FreeFMUstate(c, state);
        if (s > WARNING)
            return s;
        in->worst = OK;
    }
    if (in->nstates >= MAX_STATES) {
        shim_error(in, "fmi2GetFMUstate: %d FMU states are held already; free some (fmi2FreeFMUstate)", MAX_STATES);
        return ERROR;
    }
    fmi2FMUstate got = NULL;
    fmi2Status s = finish(in, core.getFMUstate(in->inner, &got));
    if (s <= WARNING && got)
        in->states[in->nstates++] = got;
    *state = got;
    return s;
}

EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    ENTER(c, "fmi2SetFMUstate")
    if (!state || find_state(in, state) < 0) {
        shim_error(in, "fmi2SetFMUstate: the state is not one this instance handed out and has not freed "
                       "(NULL, freed, or from another instance)");
        return ERROR;
    }
    return finish(in, core.setFMUstate(in->inner, state));
}

EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    ENTER(c, "fmi2FreeFMUstate")
    if (!state || !*state)
        return OK; /* FMI 2.0: freeing NULL is a no-op */
    int i = find_state(in, *state);
    if (i < 0) {
        shim_error(in, "fmi2FreeFMUstate: the state is not one this instance handed out and has not freed");
        return ERROR;
    }
    fmi2Status s = finish(in, core.freeFMUstate(in->inner, state));
    in->states[i] = in->states[--in->nstates];
    *state = NULL;
    return s;
}

static fmi2Status unsupported(fmi2Component c, const char *fn)
{
    Inst *in = (Inst *)c;
    shim_error(in, "%s: not supported by this FMU", fn);
    return ERROR;
}

EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n)
{
    (void)s; (void)n;
    return unsupported(c, "fmi2SerializedFMUstateSize (canSerializeFMUstate is false)");
}
EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n)
{
    (void)s; (void)b; (void)n;
    return unsupported(c, "fmi2SerializeFMUstate (canSerializeFMUstate is false)");
}
EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s)
{
    (void)s; (void)b; (void)n;
    return unsupported(c, "fmi2DeSerializeFMUstate (canSerializeFMUstate is false)");
}
EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                               const fmi2ValueReference z[], size_t nz, const fmi2Real dv[],
                                               fmi2Real dz[])
{
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}
EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                              const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives");
}
EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                               const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives");
}
EXPORT fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep (no asynchronous steps)"); }
EXPORT fmi2Status fmi2GetStatus(fmi2Component c, fmi2StatusKind s, fmi2Status *v)
{
    (void)s; (void)v;
    return unsupported(c, "fmi2GetStatus");
}
EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, fmi2StatusKind s, fmi2Integer *v)
{
    (void)s; (void)v;
    return unsupported(c, "fmi2GetIntegerStatus");
}
EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, fmi2StatusKind s, fmi2String *v)
{
    (void)s; (void)v;
    return unsupported(c, "fmi2GetStringStatus");
}
