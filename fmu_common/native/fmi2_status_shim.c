/* fmi2_status_shim.c: the FMU's binaries/<platform>/<id>.so|.dll in front of pythonfmu 0.7's generic binary.

   `pztsim build` (pztsim/native.py) compiles this file for linux64 (cc) and win64 (x86_64-w64-mingw32-gcc)
   and renames pythonfmu's own binary to binaries/<platform>/<id>.pythonfmu.so|.dll, next to it.  Every FMI
   call is forwarded to pythonfmu; the shim adds what pythonfmu 0.7 cannot do (docs/other_tools.md,
   "pythonfmu 0.7 defects" and "What the importing host needs"):

   - A Python in any host.  pythonfmu's binary links no libpython: it uses the C-API of whatever Python is in
     the process.  Before pythonfmu's binary is loaded the shim makes sure there is one: the Python already
     in the process (fmpy, libcosimpy, ...) when its symbols are visible; otherwise the library named by
     PZTSIM_LIBPYTHON, then the one `pztsim build` ran with (PZTSIM_BUILD_LIBPYTHON, recorded at build
     time), then libpython3.13 ... 3.10 through the standard library search; loaded with global symbols,
     its home set from the library's own location, initialized without signal handlers, its GIL released.
     Only CPython 3.10 to 3.13 (not the free-threaded build) is accepted; anything else is a refusal.
   - Clear refusals, never a crash: fmi2Instantiate returns NULL with one logged line for model exchange,
     a NULL name or GUID, a resource URI that is not a file URI FMI 2.0 allows (file:///p, file:/p,
     file://localhost/p, percent-encoded), a resources folder that is missing or is not a pythonfmu one, a
     GUID other than the FMU's own (resources/fmu_guid.txt), and no usable Python.
   - A call in progress: fmi2FreeInstance from another thread while a call is inside the same instance (FMI
     forbids concurrent calls on one instance; a host that makes them crashed) waits for that call to return.
     Every call counts itself busy on its instance from the lookup to its return (ENTER, with GCC's
     cleanup attribute: this file needs gcc, clang or MinGW-w64's gcc).
   - Live instances only.  A handle is an opaque number, not a pointer, and every call looks it up among
     this binary's live instances: NULL, a freed handle (fmi2FreeInstance twice included), another
     binary's or a made-up handle is fmi2Error (fmi2FreeInstance: ignored) with one line on stderr (none
     for fmi2FreeInstance(NULL)); no handle is ever reused.
   - fmi2Error.  pythonfmu maps every Python exception to fmi2Fatal (and then over-releases the slave), and
     a Python return value to fmi2OK (or fmi2Discard from do_step returning False).  The slave
     (fmu_common/facade.py) never raises for a recoverable problem: it logs the reason with status error
     and returns; the shim returns the worst status logged during the call when that is worse.
   - After fmi2Fatal the shim refuses every further call on that instance with fmi2Error and does not
     pass fmi2FreeInstance on (pythonfmu would release its Python objects a second time: a crash).
   - FMU states: fmi2SetFMUstate/fmi2FreeFMUstate of a state this instance did not hand out (or already
     freed) is fmi2Error instead of a use of freed memory; fmi2FreeFMUstate sets *state = NULL.
   - Arrays: a get or set function given a NULL vr[] or value[] with nvr > 0 (a status function: a NULL value)
     is fmi2Error with one logged line instead of a write through NULL.
   - fmi2SetDebugLogging refuses a NULL categories array (nCategories > 0), a NULL category and a name that
     is not one of the FMU's LogCategories (resources/log_categories.txt, written by `pztsim build`), with
     loggingOn unchanged; an FMU without that file accepts any name, as before.
   - Log messages reach the host's logger with every '%' doubled (pythonfmu passes the message as the printf
     format of FMI's logger); status warning and worse always, ok/info messages only with loggingOn.
   - Bounded resources: one copy of pythonfmu's binary per process (linux64: an already loaded copy with the
     same GNU build ID is reused; pythonfmu's binary holds STB_GNU_UNIQUE symbols, so glibc never unloads
     it, and a host that unpacks each FMU afresh would otherwise map a new copy every time).  The shim
     itself is not pinned: a host's dlclose/FreeLibrary unloads it.
   - pythonfmu's exit-time write into freed memory is avoided: its interpreter helper (a static
     std::shared_ptr<PyState>) is destroyed twice at exit, once by a C++ exit-time destructor and once by
     its ELF destructor; the shim resets it (pythonfmu's finalizePythonInterpreter) right after every
     fmi2Instantiate, under the GIL, so that it is empty at exit.  The Python is always running before
     pythonfmu sees it, so that helper never owns the interpreter and resetting it only joins a thread
     that has already ended.

   C99 with one GNU extension (the cleanup attribute; built with -std=gnu99), no FMI or Python headers (the
   FMI 2.0 types are declared below; the few Python functions are looked up by name). */

#define _GNU_SOURCE
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <wchar.h>

#ifdef _WIN32
#include <windows.h>
#else
#include <dlfcn.h>
#include <elf.h>
#include <limits.h>
#include <link.h>
#include <pthread.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>
#endif

#ifndef PZTSIM_BUILD_LIBPYTHON
#define PZTSIM_BUILD_LIBPYTHON ""
#endif
#define PY_MINOR_MIN 10
#define PY_MINOR_MAX 13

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
enum { ST_OK = 0, ST_WARNING = 1, ST_DISCARD = 2, ST_ERROR = 3, ST_FATAL = 4 };

typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
typedef struct {
    fmi2CallbackLogger logger;
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

#ifdef _WIN32
#define EXPORT __declspec(dllexport)
#define LIB_SUFFIX ".dll"
#define PATH_MAX_ 4096
#else
#define EXPORT __attribute__((visibility("default")))
#define LIB_SUFFIX ".so"
#define PATH_MAX_ 4096
#endif
#define MAX_STATES 256
#define SHIM "fmi2_status_shim"

/* --- the platform ------------------------------------------------------------------------------------ */
#ifdef _WIN32
typedef HMODULE Lib;
static SRWLOCK lock_ = SRWLOCK_INIT;
static void lock(void) { AcquireSRWLockExclusive(&lock_); }
static void unlock(void) { ReleaseSRWLockExclusive(&lock_); }
static void pause_ms(void) { Sleep(1); }

static wchar_t *widen(const char *s) /* UTF-8 -> a malloc'd UTF-16 string */
{
    int n = MultiByteToWideChar(CP_UTF8, 0, s, -1, NULL, 0);
    wchar_t *w = n > 0 ? (wchar_t *)calloc((size_t)n, sizeof(wchar_t)) : NULL;
    if (w)
        MultiByteToWideChar(CP_UTF8, 0, s, -1, w, n);
    return w;
}

static void narrow(const wchar_t *w, char *out, size_t n)
{
    if (!WideCharToMultiByte(CP_UTF8, 0, w, -1, out, (int)n, NULL, NULL))
        out[0] = 0;
}

static Lib lib_open(const char *path, int global)
{
    (void)global;
    wchar_t *w = widen(path);
    Lib h = NULL;
    if (w) { /* a full path: its own folder first for its dependencies; a bare name: the DLL search path */
        h = LoadLibraryExW(w, NULL, strchr(path, '\\') || strchr(path, '/') ? LOAD_WITH_ALTERED_SEARCH_PATH : 0);
        free(w);
    }
    return h;
}
static void *lib_sym(Lib h, const char *name) { return h ? (void *)GetProcAddress(h, name) : NULL; }
static void lib_close(Lib h) { FreeLibrary(h); }
static const char *lib_error(void)
{
    static char text[64];
    snprintf(text, sizeof text, "Windows error %lu", (unsigned long)GetLastError());
    return text;
}
static int lib_path(const void *addr, char *out, size_t n) /* the file of the module holding addr */
{
    HMODULE m = NULL;
    wchar_t w[PATH_MAX_];
    if (!GetModuleHandleExW(GET_MODULE_HANDLE_EX_FLAG_FROM_ADDRESS | GET_MODULE_HANDLE_EX_FLAG_UNCHANGED_REFCOUNT,
                            (LPCWSTR)addr, &m))
        return 0;
    DWORD k = GetModuleFileNameW(m, w, PATH_MAX_);
    if (k == 0 || k >= PATH_MAX_)
        return 0;
    narrow(w, out, n);
    return out[0] != 0;
}
static int path_kind(const char *path) /* 0 missing, 1 file, 2 folder */
{
    wchar_t *w = widen(path);
    DWORD a = w ? GetFileAttributesW(w) : INVALID_FILE_ATTRIBUTES;
    free(w);
    if (a == INVALID_FILE_ATTRIBUTES)
        return 0;
    return (a & FILE_ATTRIBUTE_DIRECTORY) ? 2 : 1;
}
static FILE *open_read(const char *path)
{
    wchar_t *w = widen(path);
    FILE *f = w ? _wfopen(w, L"rb") : NULL;
    free(w);
    return f;
}
#define SEP '\\'
#else
typedef void *Lib;
static pthread_mutex_t lock_ = PTHREAD_MUTEX_INITIALIZER;
static void lock(void) { pthread_mutex_lock(&lock_); }
static void unlock(void) { pthread_mutex_unlock(&lock_); }
static void pause_ms(void)
{
    struct timespec ts = {0, 1000000};
    nanosleep(&ts, NULL);
}
static Lib lib_open(const char *path, int global) { return dlopen(path, RTLD_NOW | (global ? RTLD_GLOBAL : RTLD_LOCAL)); }
static void *lib_sym(Lib h, const char *name) { return dlsym(h ? h : RTLD_DEFAULT, name); }
static void lib_close(Lib h) { dlclose(h); }
static const char *lib_error(void)
{
    const char *e = dlerror();
    return e ? e : "unknown error";
}
static int lib_path(const void *addr, char *out, size_t n)
{
    Dl_info info;
    char real[PATH_MAX];
    if (!dladdr(addr, &info) || !info.dli_fname || !info.dli_fname[0])
        return 0;
    const char *p = realpath(info.dli_fname, real) ? real : info.dli_fname;
    if (strlen(p) >= n)
        return 0;
    strcpy(out, p);
    return 1;
}
static int path_kind(const char *path)
{
    struct stat st;
    if (stat(path, &st) != 0)
        return 0;
    return S_ISDIR(st.st_mode) ? 2 : 1;
}
static FILE *open_read(const char *path) { return fopen(path, "rb"); }
#define SEP '/'
#endif

/* --- logging ------------------------------------------------------------------------------------------- */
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
        cb->logger(cb->componentEnvironment, name ? name : "", status, category ? category : "logAll", text);
    else if (status >= ST_WARNING)
        fprintf(stderr, "%s: %s\n", name ? name : SHIM, text);
}

static void host_error(const fmi2CallbackFunctions *cb, const char *name, const char *fmt, ...)
{
    char text[4096];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    host_log(cb, name, ST_ERROR, "logStatusError", text);
}

/* --- Python -------------------------------------------------------------------------------------------- */
typedef struct { int type; const char *func; const char *err_msg; int exitcode; } PyStatusC; /* PyStatus */

static struct {
    int ready;
    char version[32];
    int (*IsInitialized)(void);
    int (*GILState_Ensure)(void);
    void (*GILState_Release)(int);
} py;

static int py_minor(const char *version) /* "3.11.7 (main, ...)" -> 11; -1 when not 3.x */
{
    if (!version || version[0] != '3' || version[1] != '.' || version[2] < '0' || version[2] > '9')
        return -1;
    return atoi(version + 2);
}

static void copy_version(const char *v, char *out, size_t n)
{
    size_t k = 0;
    while (v && v[k] && v[k] != ' ' && k + 1 < n) {
        out[k] = v[k];
        ++k;
    }
    out[k] = 0;
}

/* why the Python at hand cannot serve (NULL: it can) */
static const char *unsupported_python(const char *version, char *why, size_t n)
{
    int minor = py_minor(version);
    char v[32];
    copy_version(version, v, sizeof v);
    if (minor < PY_MINOR_MIN || minor > PY_MINOR_MAX) {
        snprintf(why, n, "CPython %s, outside the supported 3.%d to 3.%d", v, PY_MINOR_MIN, PY_MINOR_MAX);
        return why;
    }
    if (strstr(version, "free-threading")) {
        snprintf(why, n, "CPython %s is a free-threaded build (pythonfmu's binary needs the default one)", v);
        return why;
    }
    return NULL;
}

static void dirname_(char *p)
{
    char *s = strrchr(p, SEP);
#ifdef _WIN32
    char *t = strrchr(p, '/');
    if (t > s)
        s = t;
#endif
    if (s)
        *s = 0;
}

/* The installation that goes with the library at lib: the folder holding lib/python3.N/os.py (Linux;
   above lib/ or lib/<multiarch>/) or Lib\os.py (Windows, next to the DLL). 1 when found. */
static int python_home(const char *lib, int minor, char *home, size_t n)
{
    char probe[PATH_MAX_];
    if (strlen(lib) >= n)
        return 0;
    strcpy(home, lib);
    dirname_(home);
#ifdef _WIN32
    (void)minor;
    snprintf(probe, sizeof probe, "%s\\Lib\\os.py", home);
    return path_kind(probe) == 1;
#else
    for (int up = 0; up < 2; ++up) {
        dirname_(home);
        snprintf(probe, sizeof probe, "%s/lib/python3.%d/os.py", home, minor);
        if (home[0] && path_kind(probe) == 1)
            return 1;
    }
    return 0;
#endif
}

/* Start the interpreter of the library lib (its file at path): home from its location, no signal handlers,
   then release the GIL for pythonfmu (which takes it per call, from any thread). */
static int start_python(Lib lib, const char *path, int minor, char *why, size_t n)
{
    void (*set_home)(const wchar_t *) = (void (*)(const wchar_t *))lib_sym(lib, "Py_SetPythonHome");
    wchar_t *(*decode)(const char *, size_t *) = (wchar_t * (*)(const char *, size_t *)) lib_sym(lib, "Py_DecodeLocale");
    void (*init_config)(void *) = (void (*)(void *))lib_sym(lib, "PyConfig_InitPythonConfig");
    PyStatusC (*init)(const void *) = (PyStatusC(*)(const void *))lib_sym(lib, "Py_InitializeFromConfig");
    void (*clear)(void *) = (void (*)(void *))lib_sym(lib, "PyConfig_Clear");
    void *(*save_thread)(void) = (void *(*)(void))lib_sym(lib, "PyEval_SaveThread");
    if (!set_home || !decode || !init_config || !init || !clear || !save_thread) {
        snprintf(why, n, "%s lacks the initialization functions of CPython 3.%d", path, minor);
        return 0;
    }
    static char home[PATH_MAX_];
    if (python_home(path, minor, home, sizeof home)) {
        static wchar_t *whome; /* Py_SetPythonHome keeps the pointer */
#ifdef _WIN32
        whome = widen(home);
#else
        whome = decode(home, NULL);
#endif
        if (!whome) {
            snprintf(why, n, "cannot convert the Python home %s", home);
            return 0;
        }
        set_home(whome);
    } else if (!getenv("PYTHONHOME")) {
        snprintf(why, n, "found %s but not its standard library (no python3.%d/os.py above it); set PYTHONHOME to "
                         "its installation", path, minor);
        return 0;
    }
    /* PyConfig's layout differs between versions; its first fields do not (3.8 to 3.14): int _config_init
       (2 = _PyConfig_INIT_PYTHON), isolated, use_environment, dev_mode, install_signal_handlers */
    int *config = (int *)calloc(1, 1 << 14);
    if (!config) {
        snprintf(why, n, "out of memory");
        return 0;
    }
    init_config(config);
    if (config[0] != 2 || config[4] != 1) {
        clear(config);
        free(config);
        snprintf(why, n, "%s: unexpected PyConfig layout", path);
        return 0;
    }
    config[4] = 0; /* no signal handlers: Ctrl-C stays the host's */
    PyStatusC status = init(config);
    clear(config);
    free(config);
    if (status.type != 0) {
        snprintf(why, n, "starting the Python of %s failed: %s%s%s", path, status.func ? status.func : "",
                 status.func ? ": " : "", status.err_msg ? status.err_msg : "(no message)");
        return 0;
    }
    save_thread();
    return 1;
}

#ifdef _WIN32
static Lib python_in_process(void)
{
    for (int minor = PY_MINOR_MAX + 3; minor >= 6; --minor) {
        char name[32];
        snprintf(name, sizeof name, "python3%d.dll", minor);
        HMODULE h = GetModuleHandleA(name);
        if (h)
            return h;
    }
    return NULL;
}
#endif

/* Ensure a running, supported CPython whose C-API is visible to pythonfmu's binary; 1, or 0 with why. */
static int ensure_python(char *why, size_t n)
{
    if (py.ready)
        return 1;
    char path[PATH_MAX_] = "";
    char tried[2048] = "";
    Lib lib = NULL;
    int (*is_init)(void) = NULL;
#ifdef _WIN32
    lib = python_in_process();
    if (lib)
        is_init = (int (*)(void))lib_sym(lib, "Py_IsInitialized");
#else
    is_init = (int (*)(void))dlsym(RTLD_DEFAULT, "Py_IsInitialized");
#endif
    if (is_init) {
        if (!lib_path((const void *)is_init, path, sizeof path))
            strcpy(path, "the process");
    } else {
        const char *override = getenv("PZTSIM_LIBPYTHON");
        const char *candidates[8];
        char names[PY_MINOR_MAX - PY_MINOR_MIN + 1][32];
        int k = 0;
        if (override && override[0]) {
            candidates[k++] = override; /* the override alone: an explicit choice is not second-guessed */
        } else {
            if (PZTSIM_BUILD_LIBPYTHON[0])
                candidates[k++] = PZTSIM_BUILD_LIBPYTHON;
            for (int minor = PY_MINOR_MAX; minor >= PY_MINOR_MIN; --minor) {
#ifdef _WIN32
                snprintf(names[PY_MINOR_MAX - minor], 32, "python3%d.dll", minor);
#else
                snprintf(names[PY_MINOR_MAX - minor], 32, "libpython3.%d.so.1.0", minor);
#endif
                candidates[k++] = names[PY_MINOR_MAX - minor];
            }
        }
        for (int i = 0; i < k && !lib; ++i) {
            Lib h = lib_open(candidates[i], 1);
            size_t used = strlen(tried);
            if (!h) {
                if (override && override[0])
                    snprintf(tried + used, sizeof tried - used, "; PZTSIM_LIBPYTHON=%s: %s", candidates[i], lib_error());
                else if (i == 0 && PZTSIM_BUILD_LIBPYTHON[0])
                    snprintf(tried + used, sizeof tried - used, "; the build's %s: not loadable", candidates[i]);
                continue;
            }
            const char *(*get_version)(void) = (const char *(*)(void))lib_sym(h, "Py_GetVersion");
            char reason[256];
            if (!get_version || unsupported_python(get_version(), reason, sizeof reason)) {
                snprintf(tried + used, sizeof tried - used, "; %s: %s", candidates[i],
                         get_version ? reason : "not a CPython library");
                lib_close(h);
                continue;
            }
            lib = h;
            is_init = (int (*)(void))lib_sym(lib, "Py_IsInitialized");
            if (!lib_path((const void *)is_init, path, sizeof path))
                snprintf(path, sizeof path, "%s", candidates[i]);
        }
        if (!lib) {
            snprintf(why, n, "no usable Python: none in this process, and no CPython 3.%d to 3.%d library found "
#ifdef _WIN32
                             "(python3NN.dll on the DLL search path"
#else
                             "(libpython3.N.so.1.0 in the library search path"
#endif
                             ", or PZTSIM_LIBPYTHON naming one)%s", PY_MINOR_MIN, PY_MINOR_MAX, tried);
            return 0;
        }
    }
    const char *(*get_version)(void) = (const char *(*)(void))lib_sym(lib, "Py_GetVersion");
    py.GILState_Ensure = (int (*)(void))lib_sym(lib, "PyGILState_Ensure");
    py.GILState_Release = (void (*)(int))lib_sym(lib, "PyGILState_Release");
    py.IsInitialized = is_init;
    char reason[256];
    if (!get_version || !py.GILState_Ensure || !py.GILState_Release) {
        snprintf(why, n, "the Python in this process (%s) is not CPython", path);
        return 0;
    }
    if (unsupported_python(get_version(), reason, sizeof reason)) {
        snprintf(why, n, "the Python in this process is %s (%s)", reason, path);
        return 0;
    }
    copy_version(get_version(), py.version, sizeof py.version);
    if (!py.IsInitialized() && !start_python(lib, path, py_minor(py.version), why, n))
        return 0;
#ifdef _WIN32
    { /* pythonfmu's DLL imports python3.dll (the stable ABI): the one next to this Python, before any other */
        char stable[PATH_MAX_];
        snprintf(stable, sizeof stable, "%s", path);
        dirname_(stable);
        strncat(stable, "\\python3.dll", sizeof stable - strlen(stable) - 1);
        if (!GetModuleHandleW(L"python3.dll") && !lib_open(stable, 0)) {
            snprintf(why, n, "cannot load %s (the stable-ABI library pythonfmu's binary imports): %s", stable,
                     lib_error());
            return 0;
        }
    }
#endif
    py.ready = 1;
    return 1;
}

/* --- pythonfmu's binary: one copy per process --------------------------------------------------------- */
static struct {
    Lib so;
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

#ifndef _WIN32
/* The GNU build ID of an ELF file (its PT_NOTE segments); its length, 0 when it has none. */
static size_t file_build_id(const char *path, unsigned char *id, size_t cap)
{
    size_t got = 0;
    FILE *f = open_read(path);
    if (!f)
        return 0;
    Elf64_Ehdr eh;
    if (fread(&eh, sizeof eh, 1, f) == 1 && memcmp(eh.e_ident, ELFMAG, SELFMAG) == 0 &&
        eh.e_ident[EI_CLASS] == ELFCLASS64 && eh.e_phentsize == sizeof(Elf64_Phdr) && eh.e_phnum < 64) {
        for (int i = 0; i < eh.e_phnum && !got; ++i) {
            Elf64_Phdr ph;
            if (fseek(f, (long)(eh.e_phoff + (Elf64_Off)i * sizeof ph), SEEK_SET) || fread(&ph, sizeof ph, 1, f) != 1)
                break;
            if (ph.p_type != PT_NOTE || ph.p_filesz > 65536)
                continue;
            unsigned char *buf = (unsigned char *)malloc(ph.p_filesz);
            if (buf && fseek(f, (long)ph.p_offset, SEEK_SET) == 0 && fread(buf, 1, ph.p_filesz, f) == ph.p_filesz) {
                for (size_t o = 0; o + 12 <= ph.p_filesz;) {
                    Elf64_Nhdr *nh = (Elf64_Nhdr *)(buf + o);
                    size_t name = (nh->n_namesz + 3) & ~(size_t)3, desc = (nh->n_descsz + 3) & ~(size_t)3;
                    if (o + 12 + name + desc > ph.p_filesz)
                        break;
                    if (nh->n_type == NT_GNU_BUILD_ID && nh->n_namesz == 4 && memcmp(buf + o + 12, "GNU", 4) == 0 &&
                        nh->n_descsz <= cap) {
                        memcpy(id, buf + o + 12 + name, nh->n_descsz);
                        got = nh->n_descsz;
                        break;
                    }
                    o += 12 + name + desc;
                }
            }
            free(buf);
        }
    }
    fclose(f);
    return got;
}

typedef struct {
    const unsigned char *id;
    size_t n;
    char found[PATH_MAX_];
} BuildIdSearch;

static int match_loaded(struct dl_phdr_info *info, size_t size, void *data)
{
    (void)size;
    BuildIdSearch *s = (BuildIdSearch *)data;
    size_t len = info->dlpi_name ? strlen(info->dlpi_name) : 0;
    if (len < 13 || strcmp(info->dlpi_name + len - 13, ".pythonfmu.so") != 0 || len >= sizeof s->found)
        return 0;
    for (int i = 0; i < info->dlpi_phnum; ++i) {
        const ElfW(Phdr) *ph = &info->dlpi_phdr[i];
        if (ph->p_type != PT_NOTE)
            continue;
        const unsigned char *p = (const unsigned char *)(info->dlpi_addr + ph->p_vaddr);
        for (size_t o = 0; o + 12 <= ph->p_memsz;) {
            const ElfW(Nhdr) *nh = (const ElfW(Nhdr) *)(p + o);
            size_t name = (nh->n_namesz + 3) & ~(size_t)3, desc = (nh->n_descsz + 3) & ~(size_t)3;
            if (o + 12 + name + desc > ph->p_memsz)
                break;
            if (nh->n_type == NT_GNU_BUILD_ID && nh->n_descsz == s->n && memcmp(p + o + 12 + name, s->id, s->n) == 0) {
                strcpy(s->found, info->dlpi_name);
                return 1;
            }
            o += 12 + name + desc;
        }
    }
    return 0;
}
#endif

static int load_core(const fmi2CallbackFunctions *cb, const char *name)
{
    if (core.so)
        return 1;
    char path[PATH_MAX_];
    if (!lib_path((const void *)&load_core, path, sizeof path - 16)) {
        host_error(cb, name, "fmi2Instantiate: %s cannot find its own file", SHIM);
        return 0;
    }
    size_t n = strlen(path), k = strlen(LIB_SUFFIX);
    if (n < k || strcmp(path + n - k, LIB_SUFFIX) != 0) {
        host_error(cb, name, "fmi2Instantiate: %s: unexpected binary name %s", SHIM, path);
        return 0;
    }
    strcpy(path + n - k, ".pythonfmu" LIB_SUFFIX);
    Lib so = NULL;
#ifndef _WIN32
    BuildIdSearch s;
    unsigned char id[64];
    s.id = id;
    s.n = file_build_id(path, id, sizeof id);
    s.found[0] = 0;
    if (s.n && dl_iterate_phdr(match_loaded, &s) && s.found[0])
        so = dlopen(s.found, RTLD_NOW | RTLD_NOLOAD); /* the same binary, loaded from another FMU's folder */
#endif
    if (!so)
        so = lib_open(path, 0);
    if (!so) {
        host_error(cb, name, "fmi2Instantiate: %s cannot load pythonfmu's binary: %s", SHIM, lib_error());
        return 0;
    }
#define LOOK(field, sym) *(void **)(&core.field) = lib_sym(so, sym)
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
    LOOK(finalize, "finalizePythonInterpreter");
#undef LOOK
    if (!core.instantiate || !core.doStep || !core.freeInstance || !core.getFMUstate || !core.setFMUstate ||
        !core.freeFMUstate) {
        host_error(cb, name, "fmi2Instantiate: %s: pythonfmu's binary %s lacks FMI functions", SHIM, path);
        memset(&core, 0, sizeof core);
        return 0;
    }
    core.so = so;
    return 1;
}

/* --- the resource URI ---------------------------------------------------------------------------------- */
static int hexval(int c)
{
    if (c >= '0' && c <= '9')
        return c - '0';
    if (c >= 'a' && c <= 'f')
        return c - 'a' + 10;
    if (c >= 'A' && c <= 'F')
        return c - 'A' + 10;
    return -1;
}

/* s starts with lower (ASCII), in any case */
static int prefix_ci(const char *s, const char *lower, size_t n)
{
    for (size_t i = 0; i < n; ++i) {
        int c = (unsigned char)s[i];
        if (c >= 'A' && c <= 'Z')
            c += 'a' - 'A';
        if (c != lower[i])
            return 0;
    }
    return 1;
}

static int valid_utf8(const unsigned char *s)
{
    while (*s) {
        int extra = *s < 0x80 ? 0 : (*s >> 5) == 6 ? 1 : (*s >> 4) == 14 ? 2 : (*s >> 3) == 30 ? 3 : -1;
        if (extra < 0 || (extra == 1 && *s < 0xC2))
            return 0;
        ++s;
        for (int i = 0; i < extra; ++i, ++s)
            if ((*s >> 6) != 2)
                return 0;
    }
    return 1;
}

/* The local path of an FMI 2.0 resource URI (RFC 3986 / RFC 8089 file URI): file:///p, file:/p and
   file://localhost/p, every %XX decoded; the scheme and "localhost" in any case.  0 with why otherwise. */
static int uri_to_path(const char *uri, char *out, size_t n, char *why, size_t wn)
{
    const char *p = uri;
    if (!prefix_ci(p, "file:", 5)) {
        snprintf(why, wn, "expected a file: URI (file:///path, file:/path or file://localhost/path)");
        return 0;
    }
    p += 5;
    if (p[0] == '/' && p[1] == '/') {
        p += 2;
        const char *end = strchr(p, '/');
        size_t host = end ? (size_t)(end - p) : strlen(p);
        if (!(host == 0 || (host == 9 && prefix_ci(p, "localhost", 9)))) {
            snprintf(why, wn, "the host \"%.*s\" in the URI: only local files (file:///path or "
                              "file://localhost/path) are supported", (int)(host > 200 ? 200 : host), p);
            return 0;
        }
        p += host;
    }
    if (p[0] != '/') {
        snprintf(why, wn, "expected an absolute path after \"file:\"");
        return 0;
    }
    size_t j = 0;
    for (; *p; ++p) {
        int c = (unsigned char)*p;
        if (c == '?' || c == '#') {
            snprintf(why, wn, "a query or fragment ('%c') in a file URI", c);
            return 0;
        }
        if (c == '%') {
            int hi = hexval(p[1]), lo = hi < 0 ? -1 : hexval(p[2]);
            if (hi < 0 || lo < 0) {
                snprintf(why, wn, "'%%' not followed by two hexadecimal digits");
                return 0;
            }
            c = hi * 16 + lo;
            p += 2;
            if (c == 0) {
                snprintf(why, wn, "%%00 (a NUL character) in the path");
                return 0;
            }
        }
        if (j + 1 >= n) {
            snprintf(why, wn, "the path is too long");
            return 0;
        }
        out[j++] = (char)c;
    }
    out[j] = 0;
    while (j > 1 && out[j - 1] == '/')
        out[--j] = 0;
#ifdef _WIN32
    /* file:///C:/dir -> C:/dir */
    if (out[0] == '/' && ((out[1] >= 'A' && out[1] <= 'Z') || (out[1] >= 'a' && out[1] <= 'z')) && out[2] == ':')
        memmove(out, out + 1, strlen(out));
    for (const unsigned char *q = (const unsigned char *)out; *q; ++q)
        if (*q >= 0x80) { /* pythonfmu 0.7 opens its files with narrow (code-page) paths on Windows */
            snprintf(why, wn, "a non-ASCII character in the path (pythonfmu's binary cannot open it on Windows)");
            return 0;
        }
#endif
    if (!valid_utf8((const unsigned char *)out)) {
        snprintf(why, wn, "the decoded path is not UTF-8");
        return 0;
    }
    if (strstr(out, "%20")) { /* pythonfmu replaces every "%20" of what it is given by a space */
        snprintf(why, wn, "the decoded path holds \"%%20\", which pythonfmu's binary would turn into a space");
        return 0;
    }
    return 1;
}

/* The first line of a small text file, without its line end; 1 when read. */
static int first_line(const char *path, char *out, size_t n)
{
    FILE *f = open_read(path);
    if (!f)
        return 0;
    int ok = fgets(out, (int)n, f) != NULL;
    fclose(f);
    if (ok)
        out[strcspn(out, "\r\n")] = 0;
    return ok;
}

/* The FMU's GUID, from resources/fmu_guid.txt (pztsim build writes it: a host need not unpack
   modelDescription.xml, and fmpy.simulate_fmu does not); 1 when read. */
static int read_guid(const char *resources, char *guid, size_t n, char *file, size_t fn)
{
    snprintf(file, fn, "%s%cfmu_guid.txt", resources, SEP);
    return first_line(file, guid, n) && guid[0];
}

/* The FMU's log categories, from resources/log_categories.txt (pztsim build writes the names of
   modelDescription.xml's LogCategories, one per line) into ``out`` as "\nname1\nname2\n"; 0 when the file is
   missing or too long (every category is accepted then, as before the file existed). */
static int read_categories(const char *resources, char *out, size_t n)
{
    char file[PATH_MAX_ + 32];
    snprintf(file, sizeof file, "%s%clog_categories.txt", resources, SEP);
    FILE *f = open_read(file);
    if (!f)
        return 0;
    out[0] = '\n';
    size_t got = fread(out + 1, 1, n - 3, f);
    int whole = feof(f) && !ferror(f);
    fclose(f);
    if (!whole)
        return 0;
    size_t j = 1;
    for (size_t i = 1; i <= got; ++i)
        if (out[i] != '\r')
            out[j++] = out[i];
    if (out[j - 1] != '\n')
        out[j++] = '\n';
    out[j] = 0;
    return 1;
}

/* --- instances ----------------------------------------------------------------------------------------- */
typedef struct {
    uintptr_t handle;               /* what the host holds: a number, never a pointer */
    fmi2Component inner;            /* pythonfmu's instance */
    fmi2CallbackFunctions host;     /* the host's callbacks (copied) */
    fmi2CallbackFunctions mine;     /* what pythonfmu gets: our logger, with this struct as environment */
    int loggingOn;
    int worst;                      /* worst status logged during the current call */
    int dead;                       /* pythonfmu returned fmi2Fatal */
    int busy;                       /* calls inside this instance now (under the lock): freed only at 0 */
    char name[256];
    char categories[1024];          /* "\nlogAll\n...\n": the FMU's log categories; empty: not known */
    fmi2FMUstate states[MAX_STATES];
    int nstates;
} Inst;

static Inst **live;  /* this binary's live instances */
static size_t nlive, caplive;
static uint32_t serial;

/* A handle: a tag of this binary's copy (its address, so two FMUs' handles differ) and a serial number that
   never repeats; the top bits make it a non-canonical address on x86-64, so it is never a valid pointer. */
static uintptr_t new_handle(void)
{
    uint64_t tag = ((uint64_t)(uintptr_t)&live >> 12) & 0xFFFFFu;
    return (uintptr_t)((0xA5Full << 52) | (tag << 32) | (uint64_t)(++serial));
}

/* the live instance of handle c (NULL: none), counted one call busier by ``busy`` (1 or 0) under the same lock */
static Inst *lookup_live(fmi2Component c, int busy)
{
    Inst *in = NULL;
    lock();
    for (size_t i = 0; i < nlive; ++i)
        if (live[i]->handle == (uintptr_t)c) {
            in = live[i];
            in->busy += busy;
            break;
        }
    unlock();
    return in;
}

static Inst *find_live(fmi2Component c) { return lookup_live(c, 0); }

/* find_live, and the instance counted busy until the caller's scope ends (``leave``, by ENTER's cleanup): a
   fmi2FreeInstance from another thread waits for the call to return instead of freeing what it uses */
static Inst *enter_live(fmi2Component c) { return lookup_live(c, 1); }

static void leave(Inst **in)
{
    if (*in) {
        lock();
        (*in)->busy--;
        unlock();
    }
}

/* after remove_live: wait (up to BUSY_WAIT_MS) until no call is inside ``in``; 1 when none is (it may be freed) */
#define BUSY_WAIT_MS 30000
static int wait_idle(Inst *in)
{
    for (int ms = 0; ms < BUSY_WAIT_MS; ++ms) {
        lock();
        int busy = in->busy;
        unlock();
        if (!busy)
            return 1;
        pause_ms();
    }
    return 0;
}

static int add_live(Inst *in)
{
    int ok = 1;
    lock();
    if (nlive == caplive) {
        size_t cap = caplive ? 2 * caplive : 16;
        Inst **grown = (Inst **)realloc(live, cap * sizeof *live);
        if (grown) {
            live = grown;
            caplive = cap;
        } else {
            ok = 0;
        }
    }
    if (ok) {
        in->handle = new_handle();
        live[nlive++] = in;
    }
    unlock();
    return ok;
}

/* removes in from the live instances; 1 when it was there (so that exactly one caller frees it) */
static int remove_live(Inst *in)
{
    int was = 0;
    lock();
    for (size_t i = 0; i < nlive; ++i)
        if (live[i] == in) {
            live[i] = live[--nlive];
            was = 1;
            break;
        }
    if (nlive == 0) {
        free(live);
        live = NULL;
        caplive = 0;
    }
    unlock();
    return was;
}

static void not_live(const char *fn, fmi2Component c)
{
    char who[PATH_MAX_] = SHIM;
    lib_path((const void *)&not_live, who, sizeof who);
    if (c)
        fprintf(stderr, "%s: %s(%p) refused: not a live instance of this FMU (freed, or not returned by its "
                        "fmi2Instantiate)\n", who, fn, c);
    else
        fprintf(stderr, "%s: %s(NULL) refused: no instance\n", who, fn);
    fflush(stderr);
}

static void shim_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                        fmi2String message, ...)
{
    Inst *in = (Inst *)env;
    if (!in)
        return;
    if (status >= ST_DISCARD && status > in->worst)
        in->worst = status;
    if (status >= ST_WARNING || in->loggingOn)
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
        host_log(&in->host, in->name, ST_ERROR, "logStatusError", text);
}

/* the status of a forwarded call: pythonfmu's, or the worst one the slave logged when that is worse */
static fmi2Status finish(Inst *in, fmi2Status s)
{
    if (s == ST_FATAL)
        in->dead = 1;
    else if (in->worst > s)
        s = in->worst;
    return s;
}

#define ENTER(c, fn)                                                                                   \
    Inst *in __attribute__((cleanup(leave))) = enter_live(c);                                          \
    if (!in) {                                                                                         \
        not_live(fn, c);                                                                               \
        return ST_ERROR;                                                                                  \
    }                                                                                                  \
    if (in->dead) {                                                                                    \
        shim_error(in, "%s: refused: this instance returned fmi2Fatal before; only fmi2FreeInstance "  \
                       "is allowed", fn);                                                              \
        return ST_ERROR;                                                                                  \
    }                                                                                                  \
    in->worst = ST_OK;

/* the forwarded call itself, after ENTER and a function's own checks */
#define CALL_CORE(fn, field, args)                                                                     \
    if (!core.field) {                                                                                 \
        shim_error(in, "%s: not provided by pythonfmu's binary", fn);                                 \
        return ST_ERROR;                                                                                  \
    }                                                                                                  \
    return finish(in, core.field args);

#define FORWARD(c, fn, field, args)                                                                    \
    {                                                                                                  \
        ENTER(c, fn)                                                                                   \
        CALL_CORE(fn, field, args)                                                                     \
    }

/* the value and value-reference arrays of the get and set functions: FMI 2.0 requires both when nvr > 0 (a NULL
   array with nvr > 0 would be read or written by pythonfmu's binary: a crash of the host) */
#define FORWARD_ARRAYS(c, fn, field, vr, nvr, value, args)                                            \
    {                                                                                                  \
        ENTER(c, fn)                                                                                   \
        if ((nvr) > 0 && (!(vr) || !(value))) {                                                        \
            shim_error(in, "%s: refused: %s is NULL with nvr = %lu (expected an array of nvr elements)", \
                       fn, !(vr) ? "vr" : "value", (unsigned long)(nvr));                              \
            return ST_ERROR;                                                                              \
        }                                                                                              \
        CALL_CORE(fn, field, args)                                                                     \
    }

#define FORWARD_POINTER(c, fn, field, value, args)                                                      \
    {                                                                                                  \
        ENTER(c, fn)                                                                                   \
        if (!(value)) {                                                                                \
            shim_error(in, "%s: refused: value is NULL (expected a pointer to write the status to)", fn); \
            return ST_ERROR;                                                                              \
        }                                                                                              \
        CALL_CORE(fn, field, args)                                                                     \
    }

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                     fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                                     fmi2Boolean visible, fmi2Boolean loggingOn)
{
    const char *name = instanceName ? instanceName : "";
    const fmi2CallbackFunctions *cb = functions;
    char why[4096], resources[PATH_MAX_], probe[PATH_MAX_ + 300], module[256], guid[256], md[PATH_MAX_ + 32];
    if (!instanceName) {
        host_error(cb, name, "fmi2Instantiate: instanceName is NULL");
        return NULL;
    }
    if (fmuType != 1) {
        host_error(cb, name, "fmi2Instantiate: this FMU is co-simulation only (fmuType = fmi2CoSimulation expected)");
        return NULL;
    }
    if (!fmuGUID) {
        host_error(cb, name, "fmi2Instantiate: fmuGUID is NULL");
        return NULL;
    }
    if (!fmuResourceLocation) {
        host_error(cb, name, "fmi2Instantiate: fmuResourceLocation is NULL");
        return NULL;
    }
    if (!uri_to_path(fmuResourceLocation, resources, sizeof resources, why, sizeof why)) {
        host_error(cb, name, "fmi2Instantiate: fmuResourceLocation \"%.1000s\" refused: %s", fmuResourceLocation, why);
        return NULL;
    }
    if (path_kind(resources) != 2) {
        host_error(cb, name, "fmi2Instantiate: the resources folder %s (fmuResourceLocation \"%.1000s\") does not "
                             "exist: unpack the whole FMU and pass the URI of its resources folder",
                   resources, fmuResourceLocation);
        return NULL;
    }
    snprintf(probe, sizeof probe, "%s%cslavemodule.txt", resources, SEP);
    if (!first_line(probe, module, sizeof module) || !module[0]) {
        host_error(cb, name, "fmi2Instantiate: %s is missing or empty: %s is not the resources folder of this FMU",
                   probe, resources);
        return NULL;
    }
    snprintf(probe, sizeof probe, "%s%c%s.py", resources, SEP, module);
    if (path_kind(probe) != 1) {
        host_error(cb, name, "fmi2Instantiate: the slave script %s is missing", probe);
        return NULL;
    }
    if (!read_guid(resources, guid, sizeof guid, md, sizeof md)) {
        host_error(cb, name, "fmi2Instantiate: cannot read %s: the GUID cannot be checked", md);
        return NULL;
    }
    if (strcmp(guid, fmuGUID) != 0) {
        host_error(cb, name, "fmi2Instantiate: fmuGUID \"%.300s\" is not this FMU's GUID \"%s\"", fmuGUID, guid);
        return NULL;
    }
    lock();
    int python = ensure_python(why, sizeof why);
    unlock();
    if (!python) {
        host_error(cb, name, "fmi2Instantiate: %s", why);
        return NULL;
    }
    lock();
    int loaded = load_core(cb, name);
    unlock();
    if (!loaded)
        return NULL;
    Inst *in = (Inst *)calloc(1, sizeof(Inst));
    if (!in) {
        host_error(cb, name, "fmi2Instantiate: out of memory");
        return NULL;
    }
    if (functions)
        in->host = *functions;
    in->mine = in->host;
    in->mine.logger = shim_logger;
    in->mine.componentEnvironment = in;
    in->loggingOn = loggingOn;
    snprintf(in->name, sizeof in->name, "%s", name);
    if (!read_categories(resources, in->categories, sizeof in->categories))
        in->categories[0] = 0;
    /* pythonfmu strips "file://" (Windows: "file:///") and decodes "%20": give it the decoded path so */
    char plain[PATH_MAX_ + 16];
    snprintf(plain, sizeof plain, SEP == '/' ? "file://%s" : "file:///%s", resources);
    /* the GIL serializes this with every other FMU's fmi2Instantiate in the process (they share pythonfmu's
       binary): pythonfmu's interpreter helper is created and reset again inside it (see the top) */
    int gil = py.GILState_Ensure();
    /* pythonfmu gets loggingOn = true always: the shim needs to see every message (it filters them) */
    in->inner = core.instantiate(instanceName, fmuType, fmuGUID, plain, &in->mine, visible, 1);
    if (core.finalize)
        core.finalize();
    py.GILState_Release(gil);
    if (!in->inner) {
        free(in);
        return NULL;
    }
    if (!add_live(in)) {
        host_error(cb, name, "fmi2Instantiate: out of memory");
        core.freeInstance(in->inner);
        free(in);
        return NULL;
    }
    return (fmi2Component)in->handle;
}

EXPORT void fmi2FreeInstance(fmi2Component c)
{
    if (!c)
        return; /* like free(NULL): a host may free what fmi2Instantiate refused */
    Inst *in = find_live(c);
    if (!in || !remove_live(in)) {
        not_live("fmi2FreeInstance", c);
        return;
    }
    /* a call of another thread still inside it (FMI forbids that; a host that does it must not crash) */
    if (!wait_idle(in)) {
        fprintf(stderr, "%s: fmi2FreeInstance(%s): a call is still inside the instance after %d s; the instance is "
                        "left allocated\n", SHIM, in->name, BUSY_WAIT_MS / 1000);
        return;
    }
    if (!in->dead) { /* after fmi2Fatal pythonfmu already released the slave's Python objects: keep them */
        in->worst = ST_OK;
        core.freeInstance(in->inner);
    }
    free(in);
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                                      const fmi2String categories[])
{
    ENTER(c, "fmi2SetDebugLogging")
    if (nCategories > 0 && !categories) {
        shim_error(in, "fmi2SetDebugLogging: refused: categories is NULL with nCategories = %zu", nCategories);
        return ST_ERROR;
    }
    for (size_t i = 0; i < nCategories; ++i) {
        if (!categories[i]) {
            shim_error(in, "fmi2SetDebugLogging: refused: categories[%zu] is NULL", i);
            return ST_ERROR;
        }
        /* a name of the FMU's LogCategories (modelDescription.xml), when the FMU lists them */
        char key[260];
        int fits = snprintf(key, sizeof key, "\n%s\n", categories[i]) < (int)sizeof key;
        if (in->categories[0] && (!fits || strchr(categories[i], '\n') || !strstr(in->categories, key))) {
            char list[sizeof in->categories];
            size_t j = 0;
            for (const char *q = in->categories + 1; *q && j + 3 < sizeof list; ++q) {
                if (*q == '\n') {
                    if (q[1]) { list[j++] = ','; list[j++] = ' '; }
                } else
                    list[j++] = *q;
            }
            list[j] = 0;
            shim_error(in, "fmi2SetDebugLogging: refused: unknown log category \"%.200s\" (categories[%zu]); "
                           "expected one of this FMU's LogCategories: %s", categories[i], i, list);
            return ST_ERROR;
        }
    }
    in->loggingOn = loggingOn;
    return ST_OK;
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
FORWARD_ARRAYS(c, "fmi2GetReal", getReal, vr, nvr, value, (in->inner, vr, nvr, value))

EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
FORWARD_ARRAYS(c, "fmi2GetInteger", getInteger, vr, nvr, value, (in->inner, vr, nvr, value))

EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
FORWARD_ARRAYS(c, "fmi2GetBoolean", getBoolean, vr, nvr, value, (in->inner, vr, nvr, value))

EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
FORWARD_ARRAYS(c, "fmi2GetString", getString, vr, nvr, value, (in->inner, vr, nvr, value))

EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
FORWARD_ARRAYS(c, "fmi2SetReal", setReal, vr, nvr, value, (in->inner, vr, nvr, value))

EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                 const fmi2Integer value[])
FORWARD_ARRAYS(c, "fmi2SetInteger", setInteger, vr, nvr, value, (in->inner, vr, nvr, value))

EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                 const fmi2Boolean value[])
FORWARD_ARRAYS(c, "fmi2SetBoolean", setBoolean, vr, nvr, value, (in->inner, vr, nvr, value))

EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
FORWARD_ARRAYS(c, "fmi2SetString", setString, vr, nvr, value, (in->inner, vr, nvr, value))

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                             fmi2Boolean noSetFMUStatePriorToCurrentPoint)
FORWARD(c, "fmi2DoStep", doStep, (in->inner, currentCommunicationPoint, communicationStepSize,
                                noSetFMUStatePriorToCurrentPoint))

EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, fmi2StatusKind s, fmi2Real *value)
FORWARD_POINTER(c, "fmi2GetRealStatus", getRealStatus, value, (in->inner, s, value))

EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, fmi2StatusKind s, fmi2Boolean *value)
FORWARD_POINTER(c, "fmi2GetBooleanStatus", getBooleanStatus, value, (in->inner, s, value))

static int find_state(Inst *in, fmi2FMUstate s)
{
    for (int i = 0; i < in->nstates; ++i)
        if (in->states[i] == s)
            return i;
    return -1;
}

static fmi2Status free_state(Inst *in, fmi2FMUstate *state)
{
    int i = find_state(in, *state);
    if (i < 0) {
        shim_error(in, "fmi2FreeFMUstate: the state is not one this instance handed out and has not freed");
        return ST_ERROR;
    }
    fmi2Status s = finish(in, core.freeFMUstate(in->inner, state));
    in->states[i] = in->states[--in->nstates];
    *state = NULL;
    return s;
}

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    ENTER(c, "fmi2GetFMUstate")
    if (!state) {
        shim_error(in, "fmi2GetFMUstate: state is NULL");
        return ST_ERROR;
    }
    if (*state && find_state(in, *state) >= 0) { /* FMI: overwrite a state given back in *state */
        fmi2Status s = free_state(in, state);
        if (s > ST_WARNING)
            return s;
        in->worst = ST_OK;
    }
    if (in->nstates >= MAX_STATES) {
        shim_error(in, "fmi2GetFMUstate: %d FMU states are held already; free some (fmi2FreeFMUstate)", MAX_STATES);
        return ST_ERROR;
    }
    fmi2FMUstate got = NULL;
    fmi2Status s = finish(in, core.getFMUstate(in->inner, &got));
    if (s <= ST_WARNING && got)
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
        return ST_ERROR;
    }
    return finish(in, core.setFMUstate(in->inner, state));
}

EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    ENTER(c, "fmi2FreeFMUstate")
    if (!state || !*state)
        return ST_OK; /* FMI 2.0: freeing NULL is a no-op */
    return free_state(in, state);
}

static fmi2Status unsupported(fmi2Component c, const char *fn)
{
    ENTER(c, fn)
    shim_error(in, "%s: not supported by this FMU", fn);
    return ST_ERROR;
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
