/* Messages to the importer's logger, the same words in every FMI version. */
/* mingw-w64's own printf, C99's %g: number_text must print as on every other platform */
#define __USE_MINGW_ANSI_STDIO 1
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmu.h"

#define MESSAGE_SIZE 1024

void log_message(const ModelInstance *comp, Status status, const char *format, ...) {
    char message[MESSAGE_SIZE];
    va_list args;
    if (comp->sink == NULL || (status < STATUS_ERROR && !comp->debug_logging)) return;
    va_start(args, format);
    vsnprintf(message, sizeof message, format, args);
    va_end(args);
    comp->sink(comp, status, status >= STATUS_ERROR ? "logStatusError" : "logAll", message);
}

int non_null(const ModelInstance *comp, const void *pointer, const char *what, const char *function) {
    if (pointer != NULL) return 1;
    log_message(comp, STATUS_ERROR, "%s: %s is NULL", function, what);
    return 0;
}

const char *number_text(double value, char buffer[NUMBER_TEXT_SIZE]) {
    int digits;
    for (digits = 15; digits < 17; digits++) {
        snprintf(buffer, NUMBER_TEXT_SIZE, "%.*g", digits, value);
        if (!isfinite(value) || strtod(buffer, NULL) == value) return buffer;
    }
    snprintf(buffer, NUMBER_TEXT_SIZE, "%.17g", value);
    return buffer;
}

int reject_parameter(const ModelInstance *comp, int idx, const char *reason) {
    char text[NUMBER_TEXT_SIZE];
    log_message(comp, STATUS_ERROR, "parameter %s = %s is invalid: %s", model_variables[idx].name,
                number_text(comp->s.values[idx], text), reason);
    return 0;
}
