// Two processes on CPU 0 ping-pong through a futex word; per hop each side also touches K
// pages (a write of one byte each): of a shared mapping, of its private memory, or none.
#define _GNU_SOURCE
#include <linux/futex.h>
#include <sched.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

static long fx(atomic_uint *w, int op, unsigned v) { return syscall(SYS_futex, w, op, v, NULL, NULL, 0); }
static uint64_t now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec * 1000000000ull + t.tv_nsec; }
static int cmp(const void *a, const void *b) { uint64_t x = *(uint64_t *)a, y = *(uint64_t *)b; return x < y ? -1 : x > y; }

int main(int argc, char **argv) {
    int k = atoi(argv[1]); int shared = argv[2][0] == 's'; int n = argc > 3 ? atoi(argv[3]) : 20000;
    int gap_us = argc > 4 ? atoi(argv[4]) : 1000;
    cpu_set_t s; CPU_ZERO(&s); CPU_SET(0, &s); sched_setaffinity(0, sizeof s, &s);
    atomic_uint *w = mmap(NULL, 4096, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
    size_t len = (size_t)(k + 1) * 2 * 4096;
    char *sh = mmap(NULL, len, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
    memset(sh, 0, len);
    pid_t p = fork();
    char *mine;
    if (shared) mine = sh + (p == 0 ? (size_t)(k + 1) * 4096 : 0);
    else { mine = mmap(NULL, (size_t)(k + 1) * 4096, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0); memset(mine, 0, (size_t)(k + 1) * 4096); }
    // w[0]: turn counter; odd = pong's turn, even = ping's.
    if (p == 0) {
        for (unsigned i = 0;; i++) {
            unsigned want = 2 * i + 1;
            unsigned v;
            while ((v = atomic_load(&w[0])) != want) { if (v == 0xffffffff) _exit(0); fx(&w[0], FUTEX_WAIT, v); }
            for (int j = 0; j < k; j++) mine[j * 4096] ++;
            atomic_store(&w[0], want + 1); fx(&w[0], FUTEX_WAKE, 1);
        }
    }
    uint64_t *rt = malloc(sizeof(uint64_t) * n);
    for (int i = 0; i < n; i++) {
        if (gap_us) { struct timespec d = {0, gap_us * 1000}; nanosleep(&d, NULL); }
        uint64_t t0 = now();
        for (int j = 0; j < k; j++) mine[j * 4096] ++;
        unsigned want = 2 * i + 1; atomic_store(&w[0], want); fx(&w[0], FUTEX_WAKE, 1);
        unsigned v;
        while ((v = atomic_load(&w[0])) != want + 1) fx(&w[0], FUTEX_WAIT, v);
        rt[i] = now() - t0;
    }
    atomic_store(&w[0], 0xffffffff); fx(&w[0], FUTEX_WAKE, 1); wait(NULL);
    qsort(rt, n, sizeof *rt, cmp);
    printf("k=%d %s one-way p50 %.2f us p90 %.2f\n", k, shared ? "shared" : "private", rt[n / 2] / 2000.0, rt[n * 9 / 10] / 2000.0);
    return 0;
}
