/* Error reporting shared by the entry points. */
#include "cl_internal.h"

#include <stdarg.h>

int cl_fail(char *err, int errlen, int code, const char *fmt, ...)
{
    if (err && errlen > 0) {
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(err, (size_t)errlen, fmt, ap);
        va_end(ap);
    }
    return code;
}

const char *cl_version(void)
{
    return "cylinderlight-clib 0.1";
}

void cl_first_error_set(cl_first_error *e, int code, const char *fmt, ...)
{
    int expected = CL_OK;
    if (!atomic_compare_exchange_strong(&e->code, &expected, code))
        return; /* an earlier error wins */
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(e->msg, sizeof e->msg, fmt, ap);
    va_end(ap);
}

int cl_first_error_report(cl_first_error *e, char *err, int errlen)
{
    int code = atomic_load(&e->code);
    return code == CL_OK ? CL_OK : cl_fail(err, errlen, code, "%s", e->msg);
}
