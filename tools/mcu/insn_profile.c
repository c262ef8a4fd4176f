/*
 * insn_profile.c - QEMU TCG plugin: executed instructions per guest PC, for tools/mcu/profile.py.
 * Counts each translated block's executions (inline add, no callback per instruction) and at
 * exit writes "pc_hex count" for every instruction of every block executed (its block's count),
 * to the file named by the argument out=PATH. Built by tools/mcu/build_insn_plugin.sh.
 */
#include <glib.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <qemu-plugin.h>

QEMU_PLUGIN_EXPORT int qemu_plugin_version = QEMU_PLUGIN_VERSION;

typedef struct {
    uint64_t count;     /* executions of the block */
    size_t n_insn;
    uint64_t *pc;       /* its instructions' addresses */
} block_t;

static GPtrArray *blocks;
static GMutex lock;
static char out_path[1024] = "insn_profile.txt";

static void tb_trans(qemu_plugin_id_t id, struct qemu_plugin_tb *tb)
{
    (void)id;
    const size_t n = qemu_plugin_tb_n_insns(tb);
    block_t *b = g_new0(block_t, 1);
    b->n_insn = n;
    b->pc = g_new(uint64_t, n);
    for (size_t i = 0; i < n; ++i) {
        b->pc[i] = qemu_plugin_insn_vaddr(qemu_plugin_tb_get_insn(tb, i));
    }
    g_mutex_lock(&lock);
    g_ptr_array_add(blocks, b);
    g_mutex_unlock(&lock);
    qemu_plugin_register_vcpu_tb_exec_inline(tb, QEMU_PLUGIN_INLINE_ADD_U64, &b->count, 1);
}

static void at_exit(qemu_plugin_id_t id, void *p)
{
    (void)id;
    (void)p;
    FILE *f = fopen(out_path, "w");
    if (f == NULL) {
        return;
    }
    for (guint i = 0; i < blocks->len; ++i) {
        const block_t *b = g_ptr_array_index(blocks, i);
        if (b->count == 0) {
            continue;
        }
        for (size_t j = 0; j < b->n_insn; ++j) {
            fprintf(f, "%" PRIx64 " %" PRIu64 "\n", b->pc[j], b->count);
        }
    }
    fclose(f);
}

QEMU_PLUGIN_EXPORT int qemu_plugin_install(qemu_plugin_id_t id, const qemu_info_t *info,
                                           int argc, char **argv)
{
    (void)info;
    for (int i = 0; i < argc; ++i) {
        if (strncmp(argv[i], "out=", 4) == 0) {
            g_strlcpy(out_path, argv[i] + 4, sizeof out_path);
        }
    }
    blocks = g_ptr_array_new();
    qemu_plugin_register_vcpu_tb_trans_cb(id, tb_trans);
    qemu_plugin_register_atexit_cb(id, at_exit, NULL);
    return 0;
}
