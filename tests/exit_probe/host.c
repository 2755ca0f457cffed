/* A C FMI 2.0 co-simulation host with no interpreter of its own, for
 * tests/test_fmpy_exit.py: it loads libpython globally (pythonfmu's binary calls the
 * CPython API of its process and starts the interpreter itself), runs the FMU 10
 * steps of 1 ms and returns from main. Its exit handler, registered before the FMU is
 * loaded, runs after the FMU's C++ exit handlers and before _dl_fini runs the
 * library's destructor: it checks that pythonfmu's static shared_ptr<PyState> is
 * empty by then (else the destructor uses the freed state: exit status 98).
 *
 * usage: host LIBPYTHON FMU_BINARY GUID RESOURCES_URI PYSTATE_OFFSET */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <unistd.h>

typedef void *(*instantiate_t)(const char *, int, const char *, const char *,
                               const void *, int, int);
typedef int (*setup_t)(void *, int, double, double, int, double);
typedef int (*call_t)(void *);
typedef int (*step_t)(void *, double, double, int);
typedef void (*free_t)(void *);

struct callbacks { void *logger, *allocate, *free, *step_finished, *environment; };

static void *fmu;
static unsigned long state_offset;

static void logger(void *env, const char *name, int status, const char *category,
                   const char *message, ...)
{
    (void)env; (void)category;
    printf("%s [%d]: %s\n", name, status, message);
}

static void check_state(void)
{
    Dl_info info;
    if (!dladdr(dlsym(fmu, "fmi2Instantiate"), &info)) {
        printf("host probe: dladdr failed\n");
        _exit(97);
    }
    void **state = (void **)((char *)info.dli_fbase + state_offset);
    fflush(stdout);
    if (state[1] != NULL) {
        fprintf(stderr, "host probe: pythonfmu still holds its PyState after the "
                        "exit handlers\n");
        _exit(98);
    }
    fprintf(stderr, "host probe: pythonfmu's PyState is empty\n");
}

static void *function(const char *name)
{
    void *f = dlsym(fmu, name);
    if (!f) {
        printf("no %s\n", name);
        exit(2);
    }
    return f;
}

int main(int argc, char **argv)
{
    if (argc != 6) {
        fprintf(stderr, "usage: host LIBPYTHON FMU_BINARY GUID RESOURCES_URI OFFSET\n");
        return 2;
    }
    state_offset = strtoul(argv[5], NULL, 0);
    atexit(check_state);
    if (!dlopen(argv[1], RTLD_NOW | RTLD_GLOBAL) || !(fmu = dlopen(argv[2], RTLD_NOW))) {
        printf("%s\n", dlerror());
        return 2;
    }
    struct callbacks cb = { (void *)logger, (void *)calloc, (void *)free, NULL, NULL };
    void *c = ((instantiate_t)function("fmi2Instantiate"))("plant", 1, argv[3], argv[4],
                                                            &cb, 0, 1);
    if (!c) {
        printf("fmi2Instantiate failed\n");
        return 3;
    }
    int status = ((setup_t)function("fmi2SetupExperiment"))(c, 0, 0.0, 0.0, 0, 0.0);
    status |= ((call_t)function("fmi2EnterInitializationMode"))(c);
    status |= ((call_t)function("fmi2ExitInitializationMode"))(c);
    for (int k = 0; k < 10; k++)
        status |= ((step_t)function("fmi2DoStep"))(c, k * 1e-3, 1e-3, 1);
    status |= ((call_t)function("fmi2Terminate"))(c);
    ((free_t)function("fmi2FreeInstance"))(c);
    printf("status %d\n", status);
    return status;
}
