/*
 * qemu-insn-count.c — a QEMU TCG plugin that counts guest instructions executed between pairs
 * of marker addresses (cisense firmware: `cisense_mark_<name>_begin` / `_end`, see
 * firmware/src/markers.rs). Built by scripts/firmware-footprint.sh:
 *
 *     gcc -shared -fPIC -O2 -o insn-count.so scripts/qemu-insn-count.c
 *
 * and loaded with
 *
 *     qemu-system-arm ... -plugin ./insn-count.so,win=belief:0x1234:0x1250 -d plugin -D log
 *
 * (up to 8 `win=NAME:BEGIN:END` arguments, addresses in hex; Thumb bit ignored). At exit it
 * writes one line per window to the QEMU log:
 *
 *     insn-window NAME windows=N total=T min=A max=B mean=M
 *
 * plus `insn-total T` for the whole run. With `prof=LO:HI:FILE` (hex code range) it also writes
 * `PC COUNT` lines to FILE for every instruction in [LO, HI) that ran (a flat profile for
 * scripts/firmware-profile.sh). The count of a window includes the marker calls'
 * own few instructions (the begin marker's body after its first instruction and the end
 * marker's first instruction).
 *
 * Debian 12's qemu-system-arm (7.2) is built with plugin support but ships no
 * qemu-plugin.h, so the handful of declarations used are written out below. They are QEMU's
 * plugin API version 1 (QEMU 7.x), which is a stable C ABI for these calls.
 */
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- QEMU plugin API v1 (subset, from include/qemu/qemu-plugin.h) ---- */
typedef uint64_t qemu_plugin_id_t;
typedef struct qemu_info_t qemu_info_t; /* only passed through */
struct qemu_plugin_tb;
struct qemu_plugin_insn;
enum qemu_plugin_cb_flags { QEMU_PLUGIN_CB_NO_REGS, QEMU_PLUGIN_CB_R_REGS, QEMU_PLUGIN_CB_RW_REGS };
enum qemu_plugin_op { QEMU_PLUGIN_INLINE_ADD_U64 };
typedef void (*qemu_plugin_vcpu_tb_trans_cb_t)(qemu_plugin_id_t id, struct qemu_plugin_tb *tb);
typedef void (*qemu_plugin_vcpu_udata_cb_t)(unsigned int vcpu_index, void *userdata);
typedef void (*qemu_plugin_udata_cb_t)(qemu_plugin_id_t id, void *userdata);
void qemu_plugin_register_vcpu_tb_trans_cb(qemu_plugin_id_t id, qemu_plugin_vcpu_tb_trans_cb_t cb);
size_t qemu_plugin_tb_n_insns(const struct qemu_plugin_tb *tb);
struct qemu_plugin_insn *qemu_plugin_tb_get_insn(const struct qemu_plugin_tb *tb, size_t idx);
uint64_t qemu_plugin_insn_vaddr(const struct qemu_plugin_insn *insn);
void qemu_plugin_register_vcpu_insn_exec_inline(struct qemu_plugin_insn *insn, enum qemu_plugin_op op,
                                                void *ptr, uint64_t imm);
void qemu_plugin_register_vcpu_insn_exec_cb(struct qemu_plugin_insn *insn, qemu_plugin_vcpu_udata_cb_t cb,
                                            enum qemu_plugin_cb_flags flags, void *userdata);
void qemu_plugin_register_atexit_cb(qemu_plugin_id_t id, qemu_plugin_udata_cb_t cb, void *userdata);
void qemu_plugin_outs(const char *string);
#define QEMU_PLUGIN_EXPORT __attribute__((visibility("default")))
QEMU_PLUGIN_EXPORT int qemu_plugin_version = 1;
/* ---- end of API subset ---- */

#define MAX_WINDOWS 8

struct window {
    char name[32];
    uint64_t begin, end;   /* marker addresses, Thumb bit cleared */
    uint64_t start;        /* instruction count at the open begin marker */
    bool open;
    uint64_t windows, total, min, max;
};

static struct window windows[MAX_WINDOWS];
static int n_windows;
static uint64_t insns; /* every executed guest instruction (single vCPU: no atomics needed) */
static uint64_t prof_lo, prof_hi;
static uint64_t *prof_counts; /* one per halfword of [prof_lo, prof_hi) */
static char prof_file[256];

static void on_begin(unsigned int vcpu, void *udata) {
    struct window *w = udata;
    (void)vcpu;
    w->start = insns;
    w->open = true;
}

static void on_end(unsigned int vcpu, void *udata) {
    struct window *w = udata;
    (void)vcpu;
    if (!w->open) return;
    uint64_t n = insns - w->start;
    w->open = false;
    if (w->windows == 0 || n < w->min) w->min = n;
    if (n > w->max) w->max = n;
    w->windows++;
    w->total += n;
}

static void on_tb_trans(qemu_plugin_id_t id, struct qemu_plugin_tb *tb) {
    (void)id;
    size_t n = qemu_plugin_tb_n_insns(tb);
    for (size_t i = 0; i < n; i++) {
        struct qemu_plugin_insn *insn = qemu_plugin_tb_get_insn(tb, i);
        uint64_t pc = qemu_plugin_insn_vaddr(insn) & ~(uint64_t)1;
        qemu_plugin_register_vcpu_insn_exec_inline(insn, QEMU_PLUGIN_INLINE_ADD_U64, &insns, 1);
        if (prof_counts && pc >= prof_lo && pc < prof_hi)
            qemu_plugin_register_vcpu_insn_exec_inline(insn, QEMU_PLUGIN_INLINE_ADD_U64,
                                                       &prof_counts[(pc - prof_lo) / 2], 1);
        for (int w = 0; w < n_windows; w++) {
            if (pc == windows[w].begin)
                qemu_plugin_register_vcpu_insn_exec_cb(insn, on_begin, QEMU_PLUGIN_CB_NO_REGS, &windows[w]);
            if (pc == windows[w].end)
                qemu_plugin_register_vcpu_insn_exec_cb(insn, on_end, QEMU_PLUGIN_CB_NO_REGS, &windows[w]);
        }
    }
}

static void on_plugin_exit(qemu_plugin_id_t id, void *udata) {
    char line[512];
    (void)id;
    (void)udata;
    for (int w = 0; w < n_windows; w++) {
        struct window *x = &windows[w];
        snprintf(line, sizeof line, "insn-window %.31s windows=%llu total=%llu min=%llu max=%llu mean=%llu\n",
                 x->name, (unsigned long long)x->windows, (unsigned long long)x->total,
                 (unsigned long long)x->min, (unsigned long long)x->max,
                 (unsigned long long)(x->windows ? x->total / x->windows : 0));
        qemu_plugin_outs(line);
    }
    snprintf(line, sizeof line, "insn-total %llu\n", (unsigned long long)insns);
    qemu_plugin_outs(line);
    if (prof_counts) {
        FILE *f = fopen(prof_file, "w");
        if (f) {
            for (uint64_t i = 0; i < (prof_hi - prof_lo) / 2; i++)
                if (prof_counts[i])
                    fprintf(f, "%llx %llu\n", (unsigned long long)(prof_lo + 2 * i), (unsigned long long)prof_counts[i]);
            fclose(f);
        }
    }
}

QEMU_PLUGIN_EXPORT int qemu_plugin_install(qemu_plugin_id_t id, const qemu_info_t *info, int argc, char **argv) {
    (void)info;
    for (int i = 0; i < argc; i++) {
        const char *a = argv[i];
        if (strncmp(a, "prof=", 5) == 0) {
            char *end = NULL;
            prof_lo = strtoull(a + 5, &end, 16);
            if (!end || *end != ':') return -1;
            prof_hi = strtoull(end + 1, &end, 16);
            if (!end || *end != ':' || prof_hi <= prof_lo || prof_hi - prof_lo > (64u << 20)) return -1;
            snprintf(prof_file, sizeof prof_file, "%s", end + 1);
            prof_counts = calloc((prof_hi - prof_lo) / 2, sizeof *prof_counts);
            if (!prof_counts) return -1;
            continue;
        }
        if (strncmp(a, "win=", 4) != 0 || n_windows == MAX_WINDOWS) {
            fprintf(stderr, "qemu-insn-count: bad or extra argument '%s' (want win=NAME:BEGIN:END)\n", a);
            return -1;
        }
        struct window *w = &windows[n_windows];
        char *end = NULL;
        const char *colon = strchr(a + 4, ':');
        if (!colon || (size_t)(colon - (a + 4)) >= sizeof w->name) {
            fprintf(stderr, "qemu-insn-count: bad window '%s'\n", a);
            return -1;
        }
        memcpy(w->name, a + 4, (size_t)(colon - (a + 4)));
        w->begin = strtoull(colon + 1, &end, 16) & ~(uint64_t)1;
        if (!end || *end != ':') {
            fprintf(stderr, "qemu-insn-count: bad window '%s'\n", a);
            return -1;
        }
        w->end = strtoull(end + 1, NULL, 16) & ~(uint64_t)1;
        n_windows++;
    }
    qemu_plugin_register_vcpu_tb_trans_cb(id, on_tb_trans);
    qemu_plugin_register_atexit_cb(id, on_plugin_exit, NULL);
    return 0;
}
