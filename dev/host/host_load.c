/* Loading a binary's FMI 2.0 functions (host.h). */
#define _POSIX_C_SOURCE 200809L

#ifdef _WIN32
#include <windows.h>
#else
#include <dlfcn.h>
#endif
#include <stdio.h>
#include <string.h>

#include "host.h"

#ifdef _WIN32
/* The same four calls on Windows (the tests run this build under Wine). */
static void *dlopen(const char *path, int flags) {
    (void)flags;
    return (void *)LoadLibraryA(path);
}

static void *dlsym(void *library, const char *name) {
    FARPROC address = GetProcAddress((HMODULE)library, name);
    void *pointer;
    memcpy(&pointer, &address, sizeof pointer); /* a function pointer, stored as dlsym's */
    return pointer;
}

static const char *dlerror(void) {
    static char text[32];
    snprintf(text, sizeof text, "error %lu", (unsigned long)GetLastError());
    return text;
}

static void dlclose(void *library) { FreeLibrary((HMODULE)library); }

#define RTLD_NOW 0
#define RTLD_LOCAL 0
#endif

void *library_open(const char *path) {
    void *library = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (library == NULL) fail("dlopen %s: %s", path, dlerror());
    return library;
}

void library_close(void *library) { dlclose(library); }

void *symbol(void *library, const char *name) {
    void *address = dlsym(library, name);
    if (address == NULL) fail("missing symbol %s", name);
    return address;
}

/* dlsym returns void *; POSIX guarantees it converts to a function pointer. */
#define LOAD(api, field, name) (*(void **)&(api)->field = symbol((api)->library, name))

void load(Api *api, const char *path) {
    api->library = library_open(path);
    LOAD(api, instantiate, "fmi2Instantiate");
    LOAD(api, free_instance, "fmi2FreeInstance");
    LOAD(api, setup_experiment, "fmi2SetupExperiment");
    LOAD(api, enter_initialization, "fmi2EnterInitializationMode");
    LOAD(api, exit_initialization, "fmi2ExitInitializationMode");
    LOAD(api, terminate, "fmi2Terminate");
    LOAD(api, reset, "fmi2Reset");
    LOAD(api, get_real, "fmi2GetReal");
    LOAD(api, set_real, "fmi2SetReal");
    LOAD(api, get_integer, "fmi2GetInteger");
    LOAD(api, set_boolean, "fmi2SetBoolean");
    LOAD(api, set_integer, "fmi2SetInteger");
    LOAD(api, do_step, "fmi2DoStep");
    LOAD(api, get_state, "fmi2GetFMUstate");
    LOAD(api, set_state, "fmi2SetFMUstate");
    LOAD(api, free_state, "fmi2FreeFMUstate");
    LOAD(api, serialized_size, "fmi2SerializedFMUstateSize");
    LOAD(api, serialize, "fmi2SerializeFMUstate");
    LOAD(api, deserialize, "fmi2DeSerializeFMUstate");
}

/* Only the Model Exchange modes need these: a co-simulation-only FMU (pythonfmu's) lacks them. */
void load_model_exchange(Api *api) {
    LOAD(api, enter_event_mode, "fmi2EnterEventMode");
    LOAD(api, new_discrete_states, "fmi2NewDiscreteStates");
    LOAD(api, enter_continuous_time_mode, "fmi2EnterContinuousTimeMode");
    LOAD(api, completed_integrator_step, "fmi2CompletedIntegratorStep");
    LOAD(api, set_time, "fmi2SetTime");
    LOAD(api, set_states, "fmi2SetContinuousStates");
    LOAD(api, get_states, "fmi2GetContinuousStates");
    LOAD(api, get_derivatives, "fmi2GetDerivatives");
    LOAD(api, get_nominals, "fmi2GetNominalsOfContinuousStates");
    LOAD(api, get_event_indicators, "fmi2GetEventIndicators");
}
