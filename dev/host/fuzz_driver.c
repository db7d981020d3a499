/* The FMI call-sequence driver of the fuzz suite (dev/fuzz_*.py).
 *
 * It reads one command per line from stdin, makes exactly that FMI call and answers with
 * one line `R <status> [results...]`, after one line `L <status> <category> <message>` per
 * message the FMU logged during the call. The fuzzer compiles it, and the FMUs from their
 * own sources, with -fsanitize=address,undefined, so a memory error or undefined behaviour
 * inside an FMU ends this process with the sanitizer's report: the fuzzer sees a crash
 * and prints the commands it sent. The driver itself trusts nothing it reads: counts are
 * bounded, slots checked, and the buffers handed to the FMU are exactly as long as the
 * command says, so the sanitizer catches an FMU that reads or writes past them.
 *
 * Reals travel as C99 hexadecimal floats (`%a`, strtod), so NaN, inf and every bit of a
 * value arrive unchanged. Blobs travel as hex. Commands (I instance slot, S state slot,
 * L library slot):
 *   load L PATH GUID              dlopen a model's binary
 *   inst I L NAME LOGGING         fmi2Instantiate (co-simulation); answers `null` on NULL
 *   free I                        fmi2FreeInstance
 *   setup I TOLDEF TOL START STOPDEF STOP | enter I | exit I | term I | reset I | cancel I
 *   debug I ON N CATEGORY...      fmi2SetDebugLogging
 *   setreal I N VR VALUE... | setint I N VR VALUE... | setbool I N VR VALUE... | setstring I N VR HEX...
 *   getreal I N VR... | getint I N VR... | getbool I N VR... | getstring I N VR...
 *   dostep I T H NOSET
 *   status I WHICH KIND           WHICH: status real integer boolean string (fmi2Get*Status)
 *   derivatives I VR              the three derivative calls, three statuses
 *   getstate I S | setstate I S | freestate I S
 *   sersize I S | serialize I S SIZE | deserialize I S HEX
 *   quit                          frees everything and exits 0 (a leak check follows)
 */
#define _POSIX_C_SOURCE 200809L

#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define MAX_LIBRARIES 8
#define MAX_INSTANCES 8
#define MAX_STATES 64
#define MAX_ITEMS 256
#define MAX_TOKENS (2 * MAX_ITEMS + 16)
#define MAX_BLOB (1 << 24)

typedef struct {
    void *handle;
    char guid[128];
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2SetDebugLoggingTYPE *debug_logging;
    fmi2SetupExperimentTYPE *setup_experiment;
    fmi2EnterInitializationModeTYPE *enter_initialization;
    fmi2ExitInitializationModeTYPE *exit_initialization;
    fmi2TerminateTYPE *terminate;
    fmi2ResetTYPE *reset;
    fmi2GetRealTYPE *get_real;
    fmi2GetIntegerTYPE *get_integer;
    fmi2GetBooleanTYPE *get_boolean;
    fmi2GetStringTYPE *get_string;
    fmi2SetRealTYPE *set_real;
    fmi2SetIntegerTYPE *set_integer;
    fmi2SetBooleanTYPE *set_boolean;
    fmi2SetStringTYPE *set_string;
    fmi2DoStepTYPE *do_step;
    fmi2CancelStepTYPE *cancel_step;
    fmi2GetStatusTYPE *get_status;
    fmi2GetRealStatusTYPE *get_real_status;
    fmi2GetIntegerStatusTYPE *get_integer_status;
    fmi2GetBooleanStatusTYPE *get_boolean_status;
    fmi2GetStringStatusTYPE *get_string_status;
    fmi2SetRealInputDerivativesTYPE *set_input_derivatives;
    fmi2GetRealOutputDerivativesTYPE *get_output_derivatives;
    fmi2GetDirectionalDerivativeTYPE *directional_derivative;
    fmi2GetFMUstateTYPE *get_state;
    fmi2SetFMUstateTYPE *set_state;
    fmi2FreeFMUstateTYPE *free_state;
    fmi2SerializedFMUstateSizeTYPE *serialized_size;
    fmi2SerializeFMUstateTYPE *serialize;
    fmi2DeSerializeFMUstateTYPE *deserialize;
} Api;

typedef struct {
    fmi2Component component;
    const Api *api;
} Instance;

static Api libraries[MAX_LIBRARIES];
static Instance instances[MAX_INSTANCES];
static fmi2FMUstate states[MAX_STATES];
static const Api *state_owner[MAX_STATES];

static void print_escaped(const char *text) {
    for (; *text; text++) {
        if (*text == '\n') fputs("\\n", stdout);
        else if (*text == '\\') fputs("\\\\", stdout);
        else putchar(*text);
    }
}

/* The FMI logger is printf-like: the message is a format, as the standard says. */
static void logger(fmi2ComponentEnvironment environment, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    char text[8192];
    va_list args;
    (void)environment, (void)instance;
    va_start(args, message);
    vsnprintf(text, sizeof text, message ? message : "(NULL)", args);
    va_end(args);
    printf("L %d %s ", (int)status, category ? category : "(NULL)");
    print_escaped(text);
    putchar('\n');
}

static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

#define BIND(field, name)                                                         \
    if ((*(void **)&api->field = dlsym(api->handle, #name)) == NULL) return 0;

static int bind(Api *api) {
    BIND(instantiate, fmi2Instantiate) BIND(free_instance, fmi2FreeInstance)
    BIND(debug_logging, fmi2SetDebugLogging) BIND(setup_experiment, fmi2SetupExperiment)
    BIND(enter_initialization, fmi2EnterInitializationMode)
    BIND(exit_initialization, fmi2ExitInitializationMode) BIND(terminate, fmi2Terminate)
    BIND(reset, fmi2Reset) BIND(get_real, fmi2GetReal) BIND(get_integer, fmi2GetInteger)
    BIND(get_boolean, fmi2GetBoolean) BIND(get_string, fmi2GetString) BIND(set_real, fmi2SetReal)
    BIND(set_integer, fmi2SetInteger) BIND(set_boolean, fmi2SetBoolean)
    BIND(set_string, fmi2SetString) BIND(do_step, fmi2DoStep) BIND(cancel_step, fmi2CancelStep)
    BIND(get_status, fmi2GetStatus) BIND(get_real_status, fmi2GetRealStatus)
    BIND(get_integer_status, fmi2GetIntegerStatus) BIND(get_boolean_status, fmi2GetBooleanStatus)
    BIND(get_string_status, fmi2GetStringStatus)
    BIND(set_input_derivatives, fmi2SetRealInputDerivatives)
    BIND(get_output_derivatives, fmi2GetRealOutputDerivatives)
    BIND(directional_derivative, fmi2GetDirectionalDerivative) BIND(get_state, fmi2GetFMUstate)
    BIND(set_state, fmi2SetFMUstate) BIND(free_state, fmi2FreeFMUstate)
    BIND(serialized_size, fmi2SerializedFMUstateSize) BIND(serialize, fmi2SerializeFMUstate)
    BIND(deserialize, fmi2DeSerializeFMUstate)
    return 1;
}

/* --- parsing: every token is checked, a bad command is the fuzzer's bug ---------------- */

static int count_tokens;
static char *tokens[MAX_TOKENS];

static void fail(const char *why) {
    printf("R bad %s\n", why);
}

static int slot(int k, int limit, long *value) {
    char *end;
    if (k >= count_tokens) return 0;
    *value = strtol(tokens[k], &end, 10);
    return *end == '\0' && *value >= 0 && *value < limit;
}

static int integer(int k, long *value) {
    char *end;
    if (k >= count_tokens) return 0;
    *value = strtol(tokens[k], &end, 10);
    return *end == '\0';
}

static int real(int k, double *value) {
    char *end;
    if (k >= count_tokens) return 0;
    *value = strtod(tokens[k], &end);
    return *end == '\0';
}

static unsigned char *hex_bytes(const char *hex, size_t *size) {
    size_t n = strlen(hex), i;
    unsigned char *bytes;
    if (n % 2 != 0 || n / 2 > MAX_BLOB) return NULL;
    *size = n / 2;
    bytes = malloc(*size ? *size : 1);
    for (i = 0; bytes != NULL && i < *size; i++) {
        unsigned int byte;
        if (sscanf(hex + 2 * i, "%2x", &byte) != 1) {
            free(bytes);
            return NULL;
        }
        bytes[i] = (unsigned char)byte;
    }
    return bytes;
}

static void print_hex(const unsigned char *bytes, size_t size) {
    size_t i;
    for (i = 0; i < size; i++) printf("%02x", bytes[i]);
}

/* The instance named by token 1, or NULL after answering why not. */
static Instance *instance_of(void) {
    long i;
    if (!slot(1, MAX_INSTANCES, &i) || instances[i].component == NULL) {
        fail("instance");
        return NULL;
    }
    return &instances[i];
}

/* `N VR...` (stride 1) or `N VR VALUE...` (stride 2) from token 2 on. */
static int items(int stride, size_t *n, fmi2ValueReference *vr) {
    long count, value;
    size_t i;
    if (!integer(2, &count) || count < 0 || count > MAX_ITEMS || 3 + stride * count > count_tokens) return 0;
    *n = (size_t)count;
    for (i = 0; i < *n; i++) {
        if (!integer(3 + stride * (int)i, &value) || value < 0 || value > 0xffffffffL) return 0;
        vr[i] = (fmi2ValueReference)value;
    }
    return 1;
}

/* --- commands ----------------------------------------------------------------------- */

static void load(void) {
    long l;
    Api *api;
    if (!slot(1, MAX_LIBRARIES, &l) || count_tokens != 4) { fail("load"); return; }
    api = &libraries[l];
    api->handle = dlopen(tokens[2], RTLD_NOW | RTLD_LOCAL);
    if (api->handle == NULL || !bind(api)) {
        printf("R bad dlopen %s\n", dlerror());
        return;
    }
    snprintf(api->guid, sizeof api->guid, "%s", tokens[3]);
    printf("R 0\n");
}

static void instantiate(void) {
    long i, l, logging;
    if (!slot(1, MAX_INSTANCES, &i) || !slot(2, MAX_LIBRARIES, &l) || libraries[l].handle == NULL ||
        count_tokens != 5 || !integer(4, &logging))
        { fail("inst"); return; }
    if (instances[i].component != NULL) { fail("inst: slot in use"); return; }
    instances[i].api = &libraries[l];
    instances[i].component = libraries[l].instantiate(tokens[3], fmi2CoSimulation, libraries[l].guid, "",
                                                      &callbacks, fmi2False, logging != 0);
    printf(instances[i].component ? "R 0\n" : "R null\n");
}

static void free_instance(void) {
    Instance *in = instance_of();
    if (in == NULL) return;
    in->api->free_instance(in->component);
    in->component = NULL;
    printf("R 0\n");
}

static void simple(const char *name) {
    Instance *in = instance_of();
    fmi2Status status;
    if (in == NULL) return;
    if (strcmp(name, "enter") == 0) status = in->api->enter_initialization(in->component);
    else if (strcmp(name, "exit") == 0) status = in->api->exit_initialization(in->component);
    else if (strcmp(name, "term") == 0) status = in->api->terminate(in->component);
    else if (strcmp(name, "reset") == 0) status = in->api->reset(in->component);
    else status = in->api->cancel_step(in->component);
    printf("R %d\n", (int)status);
}

static void setup(void) {
    Instance *in = instance_of();
    long tolerance_defined, stop_defined;
    double tolerance, start, stop;
    if (in == NULL) return;
    if (!integer(2, &tolerance_defined) || !real(3, &tolerance) || !real(4, &start) ||
        !integer(5, &stop_defined) || !real(6, &stop))
        { fail("setup"); return; }
    printf("R %d\n", (int)in->api->setup_experiment(in->component, tolerance_defined != 0, tolerance, start,
                                                     stop_defined != 0, stop));
}

static void debug(void) {
    Instance *in = instance_of();
    long on, n;
    if (in == NULL) return;
    if (!integer(2, &on) || !integer(3, &n) || n < 0 || n > MAX_ITEMS || 4 + n != count_tokens)
        { fail("debug"); return; }
    printf("R %d\n", (int)in->api->debug_logging(in->component, on != 0, (size_t)n,
                                                  (const fmi2String *)(tokens + 4)));
}

/* Arrays handed to the FMU are heap blocks of exactly n items (sanitizer-checked). */
static void *items_buffer(size_t n, size_t size) {
    return malloc(n ? n * size : 1);
}

static void set_values(char kind) {
    Instance *in = instance_of();
    fmi2ValueReference vr[MAX_ITEMS];
    size_t n, i;
    fmi2Status status;
    if (in == NULL) return;
    if (!items(2, &n, vr)) { fail("set"); return; }
    if (kind == 'r') {
        fmi2Real *values = items_buffer(n, sizeof *values);
        for (i = 0; i < n; i++) real(4 + 2 * (int)i, &values[i]);
        status = in->api->set_real(in->component, vr, n, values);
        free(values);
    } else if (kind == 's') {
        fmi2String *values = items_buffer(n, sizeof *values);
        unsigned char **texts = items_buffer(n, sizeof *texts);
        for (i = 0; i < n; i++) {
            size_t size;
            unsigned char *bytes = hex_bytes(tokens[4 + 2 * i], &size);
            texts[i] = bytes ? realloc(bytes, size + 1) : NULL;
            if (texts[i]) texts[i][size] = '\0';
            values[i] = (fmi2String)texts[i];
        }
        status = in->api->set_string(in->component, vr, n, values);
        for (i = 0; i < n; i++) free(texts[i]);
        free(texts);
        free(values);
    } else {
        fmi2Integer *values = items_buffer(n, sizeof *values);
        for (i = 0; i < n; i++) {
            long value = 0;
            integer(4 + 2 * (int)i, &value);
            values[i] = (fmi2Integer)value;
        }
        status = kind == 'i' ? in->api->set_integer(in->component, vr, n, values)
                             : in->api->set_boolean(in->component, vr, n, values);
        free(values);
    }
    printf("R %d\n", (int)status);
}

static void get_values(char kind) {
    Instance *in = instance_of();
    fmi2ValueReference vr[MAX_ITEMS];
    size_t n, i;
    fmi2Status status;
    if (in == NULL) return;
    if (!items(1, &n, vr)) { fail("get"); return; }
    if (kind == 'r') {
        fmi2Real *values = items_buffer(n, sizeof *values);
        status = in->api->get_real(in->component, vr, n, values);
        printf("R %d", (int)status);
        for (i = 0; status <= fmi2Warning && i < n; i++) printf(" %a", values[i]);
        free(values);
    } else if (kind == 's') {
        fmi2String *values = calloc(n ? n : 1, sizeof *values);
        status = in->api->get_string(in->component, vr, n, values);
        printf("R %d", (int)status);
        for (i = 0; status <= fmi2Warning && i < n; i++) {
            putchar(' ');
            if (values[i] != NULL) print_hex((const unsigned char *)values[i], strlen(values[i]));
        }
        free((void *)values);
    } else {
        fmi2Integer *values = items_buffer(n, sizeof *values);
        status = kind == 'i' ? in->api->get_integer(in->component, vr, n, values)
                             : in->api->get_boolean(in->component, vr, n, values);
        printf("R %d", (int)status);
        for (i = 0; status <= fmi2Warning && i < n; i++) printf(" %ld", (long)values[i]);
        free(values);
    }
    putchar('\n');
}

static void do_step(void) {
    Instance *in = instance_of();
    double t, h;
    long no_set;
    if (in == NULL) return;
    if (!real(2, &t) || !real(3, &h) || !integer(4, &no_set)) { fail("dostep"); return; }
    printf("R %d\n", (int)in->api->do_step(in->component, t, h, no_set != 0));
}

static void status(void) {
    Instance *in = instance_of();
    long kind;
    fmi2Status status;
    const char *which;
    if (in == NULL) return;
    if (count_tokens != 4 || !integer(3, &kind)) { fail("status"); return; }
    which = tokens[2];
    if (strcmp(which, "status") == 0) {
        fmi2Status value = fmi2OK;
        status = in->api->get_status(in->component, (fmi2StatusKind)kind, &value);
        printf("R %d %d\n", (int)status, (int)value);
    } else if (strcmp(which, "real") == 0) {
        fmi2Real value = 0.0;
        status = in->api->get_real_status(in->component, (fmi2StatusKind)kind, &value);
        printf("R %d %a\n", (int)status, value);
    } else if (strcmp(which, "integer") == 0) {
        fmi2Integer value = 0;
        status = in->api->get_integer_status(in->component, (fmi2StatusKind)kind, &value);
        printf("R %d %d\n", (int)status, (int)value);
    } else if (strcmp(which, "boolean") == 0) {
        fmi2Boolean value = fmi2False;
        status = in->api->get_boolean_status(in->component, (fmi2StatusKind)kind, &value);
        printf("R %d %d\n", (int)status, (int)value);
    } else {
        fmi2String value = NULL;
        status = in->api->get_string_status(in->component, (fmi2StatusKind)kind, &value);
        printf("R %d %s\n", (int)status, value ? "set" : "null");
    }
}

static void derivatives(void) {
    Instance *in = instance_of();
    fmi2ValueReference vr[1];
    fmi2Integer order[1] = {1};
    fmi2Real value[1] = {0.0}, seed[1] = {1.0};
    long reference;
    int a, b, c;
    if (in == NULL) return;
    if (!integer(2, &reference) || reference < 0 || reference > 0xffffffffL) { fail("derivatives"); return; }
    vr[0] = (fmi2ValueReference)reference;
    a = in->api->set_input_derivatives(in->component, vr, 1, order, value);
    b = in->api->get_output_derivatives(in->component, vr, 1, order, value);
    c = in->api->directional_derivative(in->component, vr, 1, vr, 1, seed, value);
    printf("R %d %d %d\n", a, b, c);
}

/* Token 2 as a state slot, or -1 after answering why not. */
static long state_slot(void) {
    long s;
    if (!slot(2, MAX_STATES, &s)) {
        fail("state slot");
        return -1;
    }
    return s;
}

static void state_call(const char *name) {
    Instance *in = instance_of();
    long s;
    fmi2Status status;
    if (in == NULL || (s = state_slot()) < 0) return;
    if (strcmp(name, "getstate") == 0) {
        status = in->api->get_state(in->component, &states[s]);
        if (states[s] != NULL) state_owner[s] = in->api;
    } else if (strcmp(name, "setstate") == 0) {
        status = in->api->set_state(in->component, states[s]);
    } else {
        status = in->api->free_state(in->component, &states[s]);
    }
    printf("R %d\n", (int)status);
}

static void serialized_size(void) {
    Instance *in = instance_of();
    long s;
    size_t size = 0;
    fmi2Status status;
    if (in == NULL || (s = state_slot()) < 0) return;
    status = in->api->serialized_size(in->component, states[s], &size);
    printf("R %d %lu\n", (int)status, (unsigned long)size);
}

static void serialize(void) {
    Instance *in = instance_of();
    long s, size;
    fmi2Byte *buffer;
    fmi2Status status;
    if (in == NULL || (s = state_slot()) < 0) return;
    if (!integer(3, &size) || size < 0 || size > MAX_BLOB) { fail("serialize size"); return; }
    buffer = malloc(size ? (size_t)size : 1);
    status = in->api->serialize(in->component, states[s], buffer, (size_t)size);
    printf("R %d ", (int)status);
    if (status <= fmi2Warning) print_hex((const unsigned char *)buffer, (size_t)size);
    putchar('\n');
    free(buffer);
}

static void deserialize(void) {
    Instance *in = instance_of();
    long s;
    size_t size;
    unsigned char *bytes;
    fmi2Status status;
    if (in == NULL || (s = state_slot()) < 0) return;
    bytes = count_tokens == 4 ? hex_bytes(tokens[3], &size) : (size = 0, malloc(1));
    if (bytes == NULL) { fail("deserialize hex"); return; }
    status = in->api->deserialize(in->component, (const fmi2Byte *)bytes, size, &states[s]);
    if (states[s] != NULL) state_owner[s] = in->api;
    free(bytes);
    printf("R %d\n", (int)status);
}

static void quit(void) {
    int i;
    for (i = 0; i < MAX_STATES; i++) {
        if (states[i] == NULL) continue;
        for (int k = 0; k < MAX_INSTANCES; k++) {
            if (instances[k].component != NULL && instances[k].api == state_owner[i]) {
                instances[k].api->free_state(instances[k].component, &states[i]);
                break;
            }
        }
    }
    for (i = 0; i < MAX_INSTANCES; i++)
        if (instances[i].component != NULL) instances[i].api->free_instance(instances[i].component);
    for (i = 0; i < MAX_LIBRARIES; i++)
        if (libraries[i].handle != NULL) dlclose(libraries[i].handle);
}

static void dispatch(void) {
    const char *c = tokens[0];
    if (strcmp(c, "load") == 0) load();
    else if (strcmp(c, "inst") == 0) instantiate();
    else if (strcmp(c, "free") == 0) free_instance();
    else if (strcmp(c, "setup") == 0) setup();
    else if (!strcmp(c, "enter") || !strcmp(c, "exit") || !strcmp(c, "term") || !strcmp(c, "reset") ||
             !strcmp(c, "cancel"))
        simple(c);
    else if (strcmp(c, "debug") == 0) debug();
    else if (strncmp(c, "set", 3) == 0 && strchr("ribs", c[3]) && c[3] != '\0' && strcmp(c, "setstate") != 0 &&
             strcmp(c, "setup") != 0)
        set_values(c[3]);
    else if (strcmp(c, "setstate") == 0 || strcmp(c, "getstate") == 0 || strcmp(c, "freestate") == 0)
        state_call(c);
    else if (strncmp(c, "get", 3) == 0 && c[3] != '\0' && strchr("ribs", c[3])) get_values(c[3]);
    else if (strcmp(c, "dostep") == 0) do_step();
    else if (strcmp(c, "status") == 0) status();
    else if (strcmp(c, "derivatives") == 0) derivatives();
    else if (strcmp(c, "sersize") == 0) serialized_size();
    else if (strcmp(c, "serialize") == 0) serialize();
    else if (strcmp(c, "deserialize") == 0) deserialize();
    else fail("command");
}

int main(void) {
    char *line = NULL;
    size_t capacity = 0;
    ssize_t length;
    while ((length = getline(&line, &capacity, stdin)) > 0) {
        char *token, *rest = line;
        count_tokens = 0;
        if (line[length - 1] == '\n') line[length - 1] = '\0';
        while (count_tokens < MAX_TOKENS && (token = strtok(rest, " ")) != NULL) {
            tokens[count_tokens++] = token;
            rest = NULL;
        }
        if (count_tokens == 0) continue;
        if (strcmp(tokens[0], "quit") == 0) break;
        dispatch();
        fflush(stdout);
    }
    quit();
    free(line);
    printf("R 0\n");
    return 0;
}
