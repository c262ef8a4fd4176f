/*
 * startup_mps2.c - reset code for the test images on QEMU's mps2-an386 (Cortex-M4F) and
 * mps2-an385 (Cortex-M3): copies .data, clears .bss, grants the FPU (CPACR) when there is one,
 * opens the semihosting streams, takes the command line from semihosting (SYS_GET_CMDLINE,
 * QEMU's -semihosting-config arg=...) and exits with main's status (QEMU's own exit status).
 */
#include <stdint.h>
#include <stdlib.h>

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _estack;
extern int main(int argc, char **argv);
extern void initialise_monitor_handles(void);
void Reset_Handler(void);
void Fault_Handler(void);
void _init(void);
void _fini(void);

void _init(void) {}
void _fini(void) {}

static int semihost(int op, void *arg)
{
    register int r0 __asm("r0") = op;
    register void *r1 __asm("r1") = arg;
    __asm volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

void Fault_Handler(void)
{
    static const char msg[] = "startup_mps2: fault\n";
    (void)semihost(0x04, (void *)(uintptr_t)msg); /* SYS_WRITE0 */
    exit(99);
}

void Reset_Handler(void)
{
    const uint32_t *src = &_sidata;
    for (uint32_t *dst = &_sdata; dst < &_edata;) {
        *dst++ = *src++;
    }
    for (uint32_t *dst = &_sbss; dst < &_ebss;) {
        *dst++ = 0u;
    }
#if defined(__ARM_FP) /* the M4F image; the M3 image (mps2-an385) has no FPU */
    *(volatile uint32_t *)0xE000ED88u |= 0xFu << 20; /* CPACR: CP10, CP11 full access */
    __asm volatile("dsb\n isb" ::: "memory");
#endif
    initialise_monitor_handles();
    static char cmdline[128];
    struct {
        char *buf;
        int len;
    } blk = {cmdline, (int)sizeof cmdline - 1};
    char *argv[8] = {0};
    int argc = 0;
    if (semihost(0x15, &blk) == 0) { /* SYS_GET_CMDLINE: "prog arg1 arg2 ..." */
        cmdline[blk.len] = '\0';
        for (char *p = cmdline; *p != '\0' && argc < 7;) {
            while (*p == ' ') {
                *p++ = '\0';
            }
            if (*p == '\0') {
                break;
            }
            argv[argc++] = p;
            while (*p != '\0' && *p != ' ') {
                ++p;
            }
        }
    }
    exit(main(argc, argv));
}

#define N_VECTORS 16u
typedef void (*vector_t)(void);
__attribute__((section(".isr_vector"), used)) static const vector_t vectors[N_VECTORS] = {
    (vector_t)(uintptr_t)&_estack, Reset_Handler, Fault_Handler, Fault_Handler,
    Fault_Handler, Fault_Handler, Fault_Handler, Fault_Handler,
    Fault_Handler, Fault_Handler, Fault_Handler, Fault_Handler,
    Fault_Handler, Fault_Handler, Fault_Handler, Fault_Handler,
};
