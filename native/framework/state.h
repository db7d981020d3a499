/* FMU states as bytes (state.c): a versioned, portable layout of the independent state,
 * checked field by field on the way in. */
#ifndef FLEXLINK_STATE_H
#define FLEXLINK_STATE_H

#include "fmu.h"

#if defined(__GNUC__)
#pragma GCC visibility push(hidden)
#endif

/* The most bytes a state of this model takes: what an in-memory FMUstate holds. */
size_t state_capacity(void);

/* Writes the instance's state into `blob` (state_capacity() bytes); returns its length. */
size_t state_encode(const ModelInstance *comp, unsigned char *blob);

/* Whether `size` bytes at `blob` begin with the header of a state of this model and build;
 * logs why not. Then state_length reads the length the header declares. */
int state_header_fits(const ModelInstance *comp, const unsigned char *blob, size_t size, const char *function);
size_t state_length(const unsigned char *blob);

/* Checks every field of a state and rebuilds the model data from its parameters (or
 * copies comp->data when it was built from the same ones): on success `s`, `data` and
 * `built_from` (the parameters `data` comes from) hold the state to take over; on failure
 * it logs the field and why, returns 0, and only these three were written. */
int state_decode(const ModelInstance *comp, const unsigned char *blob, size_t size, const char *function,
                 CommonState *s, CommonState *built_from, void *data);

#if defined(__GNUC__)
#pragma GCC visibility pop
#endif

#endif
