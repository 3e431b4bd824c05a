/* A work-sharing loop over pthreads: scan lines (or points) are taken from a shared counter. */
#include "cl_internal.h"

#include <pthread.h>
#include <stdlib.h>
#include <unistd.h>

/* The stack of each worker. The deepest chain of the shading needs about 1 MB (a row's lines,
 * shade_row, over a line's walk of a patch and a specular polygon: gcc -fstack-usage), more than
 * a thread gets on some hosts (RLIMIT_STACK under glibc, which users lower; 512 KB on macOS,
 * 128 KB under musl) or in Python (threading.stack_size(), which any add-on may set). So no work
 * runs on the caller's stack: every worker is started with this much, reserved and committed only
 * as it is touched. */
#define WORKER_STACK ((size_t)16 << 20)

typedef struct {
    int64_t n;
    int64_t next;
    pthread_mutex_t lock;
    void (*fn)(void *, int64_t);
    void *arg;
    cl_progress *progress;
} pool;

static int cancelled(const pool *p)
{
    return p->progress && p->progress->cancel;
}

static void *worker(void *arg)
{
    pool *p = arg;
    for (;;) {
        pthread_mutex_lock(&p->lock);
        int64_t k = p->next < p->n && !cancelled(p) ? p->next++ : -1;
        pthread_mutex_unlock(&p->lock);
        if (k < 0)
            return NULL;
        p->fn(p->arg, k);
        if (p->progress)
            __atomic_add_fetch(&p->progress->done, 1, __ATOMIC_RELAXED);
    }
}

int cl_parallel_for(int64_t n, int threads, void (*fn)(void *arg, int64_t k), void *arg,
                    cl_progress *progress)
{
    pool p = {n, 0, PTHREAD_MUTEX_INITIALIZER, fn, arg, progress};
    if (threads <= 0) {
        long c = sysconf(_SC_NPROCESSORS_ONLN);
        threads = c > 0 ? (int)c : 1;
    }
    if (threads > 64)
        threads = 64;
    if (threads > n)
        threads = n > 0 ? (int)n : 1;
    pthread_t tid[64];
    pthread_attr_t attr;
    int started = 0;
    if (pthread_attr_init(&attr) == 0) {
        if (pthread_attr_setstacksize(&attr, WORKER_STACK) == 0)
            for (int t = 0; t < threads; t++)
                if (pthread_create(&tid[started], &attr, worker, &p) == 0)
                    started++;
        pthread_attr_destroy(&attr);
    }
    /* the calling thread waits: its stack is not the library's to size */
    for (int t = 0; t < started; t++)
        pthread_join(tid[t], NULL);
    pthread_mutex_destroy(&p.lock);
    if (started == 0 && n > 0)
        return CL_ERR_NOMEM; /* not one worker could be started: nothing was done */
    return cancelled(&p) ? CL_ERR_CANCELLED : CL_OK;
}
