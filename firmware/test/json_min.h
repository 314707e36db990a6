/* A minimal JSON reader for the shared test vectors (tests only: it allocates). */
#ifndef GB_JSON_MIN_H
#define GB_JSON_MIN_H

#include <stddef.h>

enum jtype { J_NULL, J_BOOL, J_NUM, J_STR, J_ARR, J_OBJ };

typedef struct jnode {
    enum jtype type;
    double num;
    char *str;             /* J_STR; also the key when inside an object */
    char *key;
    struct jnode *child;   /* first element / member */
    struct jnode *next;
} jnode;

jnode *json_parse_file(const char *path);      /* NULL on error (message on stderr) */
const jnode *json_get(const jnode *obj, const char *key);
size_t json_len(const jnode *arr);
const jnode *json_at(const jnode *arr, size_t i);
/* Hex string -> bytes; returns the count, or -1 if not hex or over cap. */
long json_hex(const jnode *s, unsigned char *out, size_t cap);

#endif
