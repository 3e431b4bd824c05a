/* A work-sharing loop over pthreads: scan lines (or points) are taken from a shared counter. */
#include "cl_internal.h"

#include <pthread.h>
#include <stdlib.h>
#include <unistd.h>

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
    int started = 0;
    for (int t = 1; t < threads; t++)
        if (pthread_create(&tid[started], NULL, worker, &p) == 0)
            started++;
    worker(&p); /* the calling thread works too */
    for (int t = 0; t < started; t++)
        pthread_join(tid[t], NULL);
    pthread_mutex_destroy(&p.lock);
    return cancelled(&p) ? CL_ERR_CANCELLED : CL_OK;
}
