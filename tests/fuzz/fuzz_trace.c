/* fuzz_trace.c — libFuzzer target for the trace text parser and the .pmem image parser
 * (`make fuzz`).  The first input byte selects the parser; the rest is the file. */
#include <stddef.h>
#include <stdint.h>

#include "mp2/trace.h"
#include "mp2/util.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static char sink[1024];
    mp2_capture_errors(sink, sizeof sink);
    if (size == 0)
        return 0;
    if (data[0] & 1) {
        mp2_pmem_image img;
        if (pmem_parse(data + 1, size - 1, "fuzz.pmem", &img) == 0)
            pmem_free(&img);
    } else {
        mp2_program p;
        if (trace_parse(&p, "fuzz.trace", (const char *)data + 1, size - 1) == 0)
            trace_free(&p);
    }
    return 0;
}
