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
