/* FMU states as bytes: one explicit, versioned layout, the same in memory and serialised,
 * the same on every platform (little-endian, fixed-width integers, IEEE-754 doubles).
 *
 * Only the independent state is saved: the phase, the time, the tolerance, the values of
 * the parameters and inputs, and the model's own state (model_save: the continuous state
 * and the integrator's memory). Everything derived - matrices, modes, caches, indices, the
 * outputs - is rebuilt from the saved parameters when a state is read, and every field is
 * checked on the way in, so that no byte of a state reaches an index, a size or a format.
 * The CRC-32 catches accidental damage early; the checks are what make a forged state safe.
 *
 * Layout, version 1 (offsets in bytes; u32 little-endian, f64 little-endian IEEE-754):
 *     0  char[4]   "FLXS"
 *     4  u32       layout version (1)
 *     8  u32       length of the whole state in bytes, CRC included
 *    12  char[64]  model identifier, NUL-padded
 *    76  char[48]  GUID, NUL-padded
 *   124  u32       phase (1 instantiated, 2 initialization mode, 4 stepping, 8 terminated,
 *                  16 event mode, 32 continuous-time mode; the last two Model Exchange only)
 *   128  f64       time (s)
 *   136  f64       tolerance (0: none defined by the master)
 *   144  u32       count of saved variables (the parameters and inputs)
 *   148  count x   {u32 value reference, f64 value}, by value reference
 *        u32       count of model state entries
 *        count x   f64 (the model's order: models/<model>.c, model_save)
 *        u32       CRC-32 (ISO-HDLC, as zlib.crc32) of every byte before it
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "state.h"

typedef char doubles_are_ieee754_binary64[sizeof(double) == 8 ? 1 : -1];

#define MAGIC "FLXS"
#define LAYOUT_VERSION 1u
#define ID_SIZE 64
#define GUID_SIZE 48
#define HEADER_SIZE (4 + 4 + 4 + ID_SIZE + GUID_SIZE)
#define N_SAVED (N_PARAMETERS + N_INPUTS)
/* everything but the model's entries: header, common part, variables, model count, CRC */
#define FIXED_SIZE (HEADER_SIZE + 4 + 8 + 8 + 4 + 12 * N_SAVED + 4 + 4)

static const char *const PHASE_LIST = "must be 1, 2, 4 or 8 (instantiated, initialization mode, stepping, terminated) "
                                       "for co-simulation, or 1, 2, 8, 16 or 32 (16 event mode, 32 continuous-time mode) for Model Exchange";

/* --- bytes ---------------------------------------------------------------------------- */

static void put_u32(unsigned char *p, uint32_t v) {
    int i;
    for (i = 0; i < 4; i++) p[i] = (unsigned char)(v >> (8 * i));
}

static uint32_t get_u32(const unsigned char *p) {
    return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

static void put_f64(unsigned char *p, double value) {
    uint64_t bits;
    int i;
    memcpy(&bits, &value, 8);
    for (i = 0; i < 8; i++) p[i] = (unsigned char)(bits >> (8 * i));
}

static double get_f64(const unsigned char *p) {
    uint64_t bits = 0;
    double value;
    int i;
    for (i = 7; i >= 0; i--) bits = bits << 8 | p[i];
    memcpy(&value, &bits, 8);
    return value;
}

/* CRC-32 of the reflected polynomial 0xEDB88320, four bits at a time. */
static uint32_t crc32(const unsigned char *bytes, size_t size) {
    static const uint32_t NIBBLE[16] = {
        0x00000000u, 0x1DB71064u, 0x3B6E20C8u, 0x26D930ACu, 0x76DC4190u, 0x6B6B51F4u, 0x4DB26158u, 0x5005713Cu,
        0xEDB88320u, 0xF00F9344u, 0xD6D6A3E8u, 0xCB61B38Cu, 0x9B64C2B0u, 0x86D3D2D4u, 0xA00AE278u, 0xBDBDF21Cu};
    uint32_t crc = 0xFFFFFFFFu;
    size_t i;
    for (i = 0; i < size; i++) {
        crc ^= bytes[i];
        crc = (crc >> 4) ^ NIBBLE[crc & 15u];
        crc = (crc >> 4) ^ NIBBLE[crc & 15u];
    }
    return crc ^ 0xFFFFFFFFu;
}

static int saved(const VariableInfo *v) {
    return v->causality == CAUSALITY_PARAMETER || v->causality == CAUSALITY_INPUT;
}

size_t state_capacity(void) { return FIXED_SIZE + 8 * model_state_capacity; }

/* --- writing -------------------------------------------------------------------------- */

size_t state_encode(const ModelInstance *comp, unsigned char *blob) {
    double model[MODEL_STATE_MAX];
    size_t count = model_state_length(comp->data), length = FIXED_SIZE + 8 * count, i;
    unsigned char *p = blob;
    memset(blob, 0, HEADER_SIZE);
    memcpy(p, MAGIC, 4);
    put_u32(p + 4, LAYOUT_VERSION);
    put_u32(p + 8, (uint32_t)length);
    strncpy((char *)p + 12, MODEL_IDENTIFIER, ID_SIZE - 1);
    strncpy((char *)p + 12 + ID_SIZE, MODEL_GUID, GUID_SIZE - 1);
    p += HEADER_SIZE;
    put_u32(p, (uint32_t)comp->s.phase);
    put_f64(p + 4, comp->s.time);
    put_f64(p + 12, comp->s.tolerance);
    put_u32(p + 20, N_SAVED);
    p += 24;
    for (i = 0; i < N_VARIABLES; i++)
        if (saved(&model_variables[i])) {
            put_u32(p, model_variables[i].vr);
            put_f64(p + 4, comp->s.values[i]);
            p += 12;
        }
    model_save(comp->data, model);
    put_u32(p, (uint32_t)count);
    p += 4;
    for (i = 0; i < count; i++, p += 8) put_f64(p, model[i]);
    put_u32(p, crc32(blob, length - 4));
    return length;
}

/* --- reading -------------------------------------------------------------------------- */

/* A header text field as a printable C string (it comes from outside). */
static const char *printable(const unsigned char *field, size_t size, char *out) {
    size_t i;
    for (i = 0; i + 1 < size && field[i] != '\0'; i++) out[i] = field[i] >= 32 && field[i] < 127 ? (char)field[i] : '?';
    out[i] = '\0';
    return out;
}

static int refuse(const ModelInstance *comp, const char *function, const char *field, double value, const char *reason) {
    char text[NUMBER_TEXT_SIZE];
    log_message(comp, STATUS_ERROR, "%s: FMU state field %s = %s is invalid: %s; the instance is unchanged", function,
                field, number_text(value, text), reason);
    return 0;
}

int state_header_fits(const ModelInstance *comp, const unsigned char *blob, size_t size, const char *function) {
    char expected_id[ID_SIZE] = {0}, expected_guid[GUID_SIZE] = {0}, id[ID_SIZE], guid[GUID_SIZE];
    if (size < HEADER_SIZE) {
        log_message(comp, STATUS_ERROR, "%s: %lu bytes are too few for an FMU state (its header alone has %d)", function,
                    (unsigned long)size, HEADER_SIZE);
        return 0;
    }
    if (memcmp(blob, MAGIC, 4) != 0) {
        log_message(comp, STATUS_ERROR, "%s: the data is not a flexlink FMU state (it does not begin with %s)", function,
                    MAGIC);
        return 0;
    }
    if (get_u32(blob + 4) != LAYOUT_VERSION) {
        log_message(comp, STATUS_ERROR, "%s: the FMU state has layout version %lu; this build reads version %u", function,
                    (unsigned long)get_u32(blob + 4), LAYOUT_VERSION);
        return 0;
    }
    strncpy(expected_id, MODEL_IDENTIFIER, ID_SIZE - 1);
    strncpy(expected_guid, MODEL_GUID, GUID_SIZE - 1);
    if (memcmp(blob + 12, expected_id, ID_SIZE) != 0 || memcmp(blob + 12 + ID_SIZE, expected_guid, GUID_SIZE) != 0) {
        log_message(comp, STATUS_ERROR, "%s: the FMU state belongs to %s %s, not to %s %s", function,
                    printable(blob + 12, ID_SIZE, id), printable(blob + 12 + ID_SIZE, GUID_SIZE, guid),
                    MODEL_IDENTIFIER, MODEL_GUID);
        return 0;
    }
    return 1;
}

size_t state_length(const unsigned char *blob) { return get_u32(blob + 8); }

/* The length and the checksum: the state is whole. */
static int state_whole(const ModelInstance *comp, const unsigned char *blob, size_t size, const char *function) {
    size_t count, length = state_length(blob);
    uint32_t stored, computed;
    if (size < FIXED_SIZE || length != size) {
        log_message(comp, STATUS_ERROR, "%s: the FMU state has %lu bytes and its header says %lu; a state of this model "
                    "has %lu to %lu", function, (unsigned long)size, (unsigned long)length,
                    (unsigned long)FIXED_SIZE, (unsigned long)state_capacity());
        return 0;
    }
    count = get_u32(blob + FIXED_SIZE - 8);
    if (count > model_state_capacity || count > MODEL_STATE_MAX || size != FIXED_SIZE + 8 * count) {
        log_message(comp, STATUS_ERROR, "%s: the FMU state says it holds %lu model entries in %lu bytes; this model has at "
                    "most %lu, in %lu bytes", function, (unsigned long)count, (unsigned long)size,
                    (unsigned long)model_state_capacity, (unsigned long)(FIXED_SIZE + 8 * count));
        return 0;
    }
    stored = get_u32(blob + size - 4), computed = crc32(blob, size - 4);
    if (stored != computed) {
        log_message(comp, STATUS_ERROR, "%s: the FMU state is damaged: its CRC-32 is %08lx, the bytes give %08lx", function,
                    (unsigned long)stored, (unsigned long)computed);
        return 0;
    }
    return 1;
}

/* A phase of this instance's interface: a co-simulation state does not fit a Model Exchange
 * instance, nor the reverse. */
static int known_phase(const ModelInstance *comp, uint32_t phase) {
    if (phase == PHASE_INSTANTIATED || phase == PHASE_INITIALIZATION || phase == PHASE_TERMINATED) return 1;
    if (comp->interface == INTERFACE_MODEL_EXCHANGE) return phase == PHASE_EVENT || phase == PHASE_CONTINUOUS;
    return phase == PHASE_STEPPING;
}

static int initialised(Phase phase) {
    return (phase & INITIALIZED_PHASES) || phase == PHASE_TERMINATED;
}

/* Phase, time, tolerance and the saved variables into `s`; the outputs are left to the model. */
static int read_common(const ModelInstance *comp, const unsigned char *p, const char *function, CommonState *s) {
    uint32_t phase = get_u32(p), count = get_u32(p + 20);
    int i, after_initialisation;
    if (!known_phase(comp, phase)) return refuse(comp, function, "phase", phase, PHASE_LIST);
    s->phase = (Phase)phase;
    s->time = get_f64(p + 4);
    s->tolerance = get_f64(p + 12);
    if (!isfinite(s->time)) return refuse(comp, function, "time", s->time, "must be a finite number");
    if (!(s->tolerance == 0.0 || (isfinite(s->tolerance) && s->tolerance > 0.0)))
        return refuse(comp, function, "tolerance", s->tolerance, "must be 0 (none) or positive and finite");
    if (count != N_SAVED) return refuse(comp, function, "variable count", count, "does not match this model");
    /* after initialisation the parameters passed their rules; before, they need not yet */
    after_initialisation = initialised(s->phase);
    p += 24;
    for (i = 0; i < N_VARIABLES; i++) {
        const VariableInfo *v = &model_variables[i];
        const char *problem;
        s->values[i] = 0.0; /* outputs and locals: published from the model state below */
        if (!saved(v)) continue;
        if (get_u32(p) != v->vr)
            return refuse(comp, function, "value reference", get_u32(p), "is not the next saved variable's");
        s->values[i] = get_f64(p + 4);
        p += 12;
        problem = v->causality == CAUSALITY_PARAMETER && after_initialisation ? parameter_problem(i, s->values[i])
                  : !isfinite(s->values[i])                         ? "must be a finite number"
                  : v->type == TYPE_INTEGER && !integer_value(s->values[i]) ? "must be a whole 32-bit number"
                                                                            : NULL;
        if (problem != NULL) return refuse(comp, function, v->name, s->values[i], problem);
    }
    return 1;
}

/* Whether the instance's data was built from the parameters and tolerance of `basis`
 * (bit for bit: -0.0 is not 0.0 here). */
static int built_alike(const ModelInstance *comp, const CommonState *basis) {
    int i;
    if (memcmp(&comp->built_from.tolerance, &basis->tolerance, sizeof basis->tolerance) != 0) return 0;
    for (i = 0; i < N_PARAMETERS; i++) {
        int idx = parameter_rules[i].idx;
        if (memcmp(&comp->built_from.values[idx], &basis->values[idx], sizeof(double)) != 0) return 0;
    }
    return 1;
}

int state_decode(const ModelInstance *comp, const unsigned char *blob, size_t size, const char *function,
                 CommonState *s, CommonState *built_from, void *data) {
    ModelInstance basis = *comp;
    double model[MODEL_STATE_MAX];
    char field[MODEL_FIELD_SIZE] = "";
    const char *problem;
    size_t count, entry = 0, i;
    int bad;
    if (!state_header_fits(comp, blob, size, function) || !state_whole(comp, blob, size, function) ||
        !read_common(comp, blob + HEADER_SIZE, function, s))
        return 0;
    /* The model data is rebuilt from the parameters it was built from: the saved ones after
     * initialisation, the start values before (as after instantiation). */
    basis.s = *s;
    if (!initialised(s->phase)) {
        basis.s.tolerance = 0.0;
        for (i = 0; i < N_VARIABLES; i++) basis.s.values[i] = model_variables[i].start;
    }
    *built_from = basis.s;
    if (built_alike(comp, &basis.s)) memcpy(data, comp->data, model_data_size);
    else if (prepare_model(&basis, data) != STATUS_OK) {
        log_message(comp, STATUS_ERROR, "%s: the FMU state's parameters give no usable model (see above); the instance "
                    "is unchanged", function);
        return 0;
    }
    count = get_u32(blob + FIXED_SIZE - 8);
    if (count != model_state_length(data))
        return refuse(comp, function, "model state count", (double)count, "does not fit the saved parameters");
    for (i = 0; i < count; i++) model[i] = get_f64(blob + FIXED_SIZE - 4 + 8 * i);
    problem = model_load(data, model, &entry);
    if (problem != NULL) {
        model_state_name(data, entry, field);
        return refuse(comp, function, field, model[entry], problem);
    }
    model_publish(data, s->values);
    bad = first_non_finite_output(s->values);
    if (bad >= 0)
        return refuse(comp, function, model_variables[bad].name, s->values[bad],
                      "the saved model state gives a non-finite value");
    return 1;
}
