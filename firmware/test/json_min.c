#include "json_min.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *p;

static void ws(void) { while (*p == ' ' || *p == '\n' || *p == '\r' || *p == '\t') p++; }

static jnode *value(void);

static char *string(void)
{
    const char *s = ++p;
    char *out;
    size_t n = 0;
    while (*p && *p != '"') {
        if (*p == '\\') p++;
        p++;
    }
    if (*p != '"') return NULL;
    out = malloc((size_t)(p - s) + 1);
    while (s < p) {
        if (*s == '\\') s++;
        out[n++] = *s++;
    }
    out[n] = 0;
    p++;
    return out;
}

static jnode *node(enum jtype t)
{
    jnode *n = calloc(1, sizeof *n);
    n->type = t;
    return n;
}

static jnode *container(char close, enum jtype t)
{
    jnode *n = node(t), **tail = &n->child;
    p++;
    ws();
    if (*p == close) { p++; return n; }
    for (;;) {
        char *key = NULL;
        jnode *v;
        ws();
        if (t == J_OBJ) {
            if (*p != '"' || !(key = string())) return NULL;
            ws();
            if (*p++ != ':') return NULL;
        }
        if (!(v = value())) return NULL;
        v->key = key;
        *tail = v;
        tail = &v->next;
        ws();
        if (*p == ',') { p++; continue; }
        if (*p == close) { p++; return n; }
        return NULL;
    }
}

static jnode *value(void)
{
    jnode *n;
    char *end;
    ws();
    switch (*p) {
    case '{': return container('}', J_OBJ);
    case '[': return container(']', J_ARR);
    case '"': n = node(J_STR); n->str = string(); return n->str ? n : NULL;
    case 't': p += 4; n = node(J_BOOL); n->num = 1; return n;
    case 'f': p += 5; n = node(J_BOOL); return n;
    case 'n': p += 4; return node(J_NULL);
    default:
        n = node(J_NUM);
        n->num = strtod(p, &end);
        if (end == p) return NULL;
        p = end;
        return n;
    }
}

jnode *json_parse_file(const char *path)
{
    FILE *f = fopen(path, "rb");
    long size;
    char *text;
    jnode *root;
    if (!f) { perror(path); return NULL; }
    fseek(f, 0, SEEK_END);
    size = ftell(f);
    fseek(f, 0, SEEK_SET);
    text = malloc((size_t)size + 1);
    if (fread(text, 1, (size_t)size, f) != (size_t)size) { fclose(f); return NULL; }
    fclose(f);
    text[size] = 0;
    p = text;
    root = value();
    if (!root) fprintf(stderr, "%s: not JSON this reader understands near byte %ld\n", path, (long)(p - text));
    return root;
}

const jnode *json_get(const jnode *obj, const char *key)
{
    const jnode *c;
    for (c = obj ? obj->child : NULL; c; c = c->next)
        if (c->key && strcmp(c->key, key) == 0) return c;
    return NULL;
}

size_t json_len(const jnode *arr)
{
    size_t n = 0;
    const jnode *c;
    for (c = arr ? arr->child : NULL; c; c = c->next) n++;
    return n;
}

const jnode *json_at(const jnode *arr, size_t i)
{
    const jnode *c = arr ? arr->child : NULL;
    while (c && i--) c = c->next;
    return c;
}

long json_hex(const jnode *s, unsigned char *out, size_t cap)
{
    size_t n, i;
    if (!s || s->type != J_STR) return -1;
    n = strlen(s->str);
    if (n % 2 || n / 2 > cap) return -1;
    for (i = 0; i < n / 2; i++) {
        unsigned v;
        if (sscanf(s->str + 2 * i, "%2x", &v) != 1) return -1;
        out[i] = (unsigned char)v;
    }
    return (long)(n / 2);
}
