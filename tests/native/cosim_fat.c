/* tests/native/cosim_fat.c: OSP libcosim's C library (libcosimc, from the libcosimpy wheel) runs an SSP
   archive from a plain C program: every step must succeed; prints the largest |e| of one instance.

   cosim_fat LIBCOSIMC ARCHIVE.ssp STEPS INSTANCE VARIABLE
   prints "steps N", "max_abs <value>", then "ok"; exits 1 with libcosim's message on a failed step. */
#include <dlfcn.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define NAME_MAX_SIZE 1024 /* SLAVE_NAME_MAX_SIZE in cosim.h */
typedef struct { char name[NAME_MAX_SIZE]; int index; } SlaveInfo;
typedef struct { char name[NAME_MAX_SIZE]; uint32_t reference; int type, causality, variability; } VariableInfo;

int main(int argc, char **argv)
{
    if (argc < 6)
        return 2;
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen: %s\n", dlerror());
        return 3;
    }
#define FN(ret, name, args) ret(*name) args = (ret(*) args)dlsym(lib, "cosim_" #name)
    FN(void, log_set_output_level, (int));
    FN(void *, ssp_execution_create, (const char *, _Bool, int64_t));
    FN(int, execution_get_num_slaves, (void *));
    FN(int, execution_get_slave_infos, (void *, SlaveInfo *, size_t));
    FN(int, slave_get_num_variables, (void *, int));
    FN(int, slave_get_variables, (void *, int, VariableInfo *, size_t));
    FN(void *, last_value_observer_create, (void));
    FN(int, execution_add_observer, (void *, void *));
    FN(int, execution_step, (void *, int64_t));
    FN(int, observer_slave_get_real, (void *, int, const uint32_t *, size_t, double *));
    FN(int, execution_destroy, (void *));
    FN(int, observer_destroy, (void *));
    FN(const char *, last_error_message, (void));
    if (!ssp_execution_create || !execution_step || !observer_slave_get_real) {
        fprintf(stderr, "libcosimc lacks functions\n");
        return 3;
    }
    log_set_output_level(3); /* warnings and worse */
    void *ex = ssp_execution_create(argv[2], 0, 0);
    if (!ex) {
        fprintf(stderr, "cosim_ssp_execution_create: %s\n", last_error_message());
        return 1;
    }
    int n = execution_get_num_slaves(ex), slave = -1;
    SlaveInfo *infos = calloc((size_t)n, sizeof *infos);
    execution_get_slave_infos(ex, infos, (size_t)n);
    for (int i = 0; i < n; ++i)
        if (strcmp(infos[i].name, argv[4]) == 0)
            slave = infos[i].index;
    if (slave < 0) {
        fprintf(stderr, "no instance %s\n", argv[4]);
        return 1;
    }
    int nv = slave_get_num_variables(ex, slave);
    VariableInfo *vars = calloc((size_t)nv, sizeof *vars);
    slave_get_variables(ex, slave, vars, (size_t)nv);
    int64_t found = -1;
    for (int i = 0; i < nv; ++i)
        if (strcmp(vars[i].name, argv[5]) == 0 && vars[i].type == 0)
            found = vars[i].reference;
    if (found < 0) {
        fprintf(stderr, "no Real variable %s.%s\n", argv[4], argv[5]);
        return 1;
    }
    uint32_t vr = (uint32_t)found;
    void *obs = last_value_observer_create();
    execution_add_observer(ex, obs);
    long steps = atol(argv[3]);
    double worst = 0.0, value = 0.0;
    for (long k = 0; k < steps; ++k) {
        if (execution_step(ex, 1) != 0) {
            fprintf(stderr, "step %ld failed: %s\n", k, last_error_message());
            return 1;
        }
        if (observer_slave_get_real(obs, slave, &vr, 1, &value) != 0 || !isfinite(value)) {
            fprintf(stderr, "step %ld: cannot read %s.%s\n", k, argv[4], argv[5]);
            return 1;
        }
        if (fabs(value) > worst)
            worst = fabs(value);
    }
    execution_destroy(ex);
    observer_destroy(obs);
    printf("steps %ld\nmax_abs %.9g\nok\n", steps, worst);
    return 0;
}
