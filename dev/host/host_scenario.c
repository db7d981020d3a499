/* The scenario file (host.h's comment gives its lines). */
#include <stdio.h>
#include <string.h>

#include "host.h"

static size_t add(size_t *count, const char *what) {
    if (*count >= MAX_ITEMS) fail("too many %s lines", what);
    return (*count)++;
}

static void parse_line(Scenario *s, const char *line) {
    char key[32];
    unsigned vr;
    double value;
    long k;
    size_t i;
    if (sscanf(line, "%31s", key) != 1 || key[0] == '#') return;
    if (strcmp(key, "library") == 0 && sscanf(line, "%*s %1023s", s->library) == 1) return;
    if (strcmp(key, "guid") == 0 && sscanf(line, "%*s %127s", s->guid) == 1) return;
    if (strcmp(key, "resources") == 0 && sscanf(line, "%*s %1023s", s->resources) == 1) return;
    if (strcmp(key, "step") == 0 && sscanf(line, "%*s %lf", &s->step) == 1) return;
    if (strcmp(key, "steps") == 0 && sscanf(line, "%*s %ld", &s->steps) == 1) return;
    if (strcmp(key, "tolerance") == 0 && sscanf(line, "%*s %lf", &s->tolerance) == 1) return;
    if (strcmp(key, "states") == 0 && sscanf(line, "%*s %ld", &s->states) == 1) return;
    if (strcmp(key, "foreign") == 0 && sscanf(line, "%*s %1023s %127s", s->foreign_library, s->foreign_guid) == 2)
        return;
    if (strcmp(key, "param") == 0 && sscanf(line, "%*s %u %lf", &vr, &value) == 2) {
        i = add(&s->n_params, key);
        s->param_vr[i] = vr, s->param_value[i] = value;
    } else if (strcmp(key, "iparam") == 0 && sscanf(line, "%*s %u %ld", &vr, &k) == 2 && k >= -2147483647L &&
               k <= 2147483647L) {
        i = add(&s->n_iparams, key);
        s->iparam_vr[i] = vr, s->iparam_value[i] = (fmi2Integer)k;
    } else if (strcmp(key, "output") == 0 && sscanf(line, "%*s %u", &vr) == 1) {
        s->output_vr[add(&s->n_outputs, key)] = vr;
    } else if (strcmp(key, "input") == 0 && sscanf(line, "%*s %u", &vr) == 1) {
        s->input_vr[add(&s->n_inputs, key)] = vr;
    } else if (strcmp(key, "at") == 0 && sscanf(line, "%*s %ld %u %lf", &k, &vr, &value) == 3) {
        i = add(&s->n_events, key);
        s->event_step[i] = k, s->event_vr[i] = vr, s->event_value[i] = value;
    } else if (strcmp(key, "invalid") == 0 && sscanf(line, "%*s %u %lf", &vr, &value) == 2) {
        i = add(&s->n_invalid, key);
        s->invalid_vr[i] = vr, s->invalid_value[i] = value;
    } else if (strcmp(key, "fixed") == 0 && sscanf(line, "%*s %u", &vr) == 1) {
        s->fixed_vr[add(&s->n_fixed, key)] = vr;
    } else {
        fail("cannot read scenario line: %s", line);
    }
}

void read_scenario(Scenario *s, const char *path) {
    char line[2048];
    FILE *file = fopen(path, "r");
    if (file == NULL) fail("cannot open %s", path);
    memset(s, 0, sizeof *s);
    while (fgets(line, sizeof line, file)) parse_line(s, line);
    fclose(file);
    if (!s->library[0] || !s->guid[0] || !(s->step > 0) || s->steps <= 0) fail("incomplete scenario %s", path);
}

/* The value of every input at step k: the last `at` line at or before k. */
void inputs_at(const Scenario *s, long k, double *values) {
    size_t i, e;
    for (i = 0; i < s->n_inputs; i++) {
        values[i] = 0.0;
        for (e = 0; e < s->n_events; e++)
            if (s->event_vr[e] == s->input_vr[i] && s->event_step[e] <= k) values[i] = s->event_value[e];
    }
}

int has_event(const Scenario *s, long k) {
    size_t e;
    for (e = 0; e < s->n_events; e++)
        if (s->event_step[e] == k) return 1;
    return 0;
}
