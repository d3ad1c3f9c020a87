/* tinspect_args.h — the command line of the tinspect verbs that take two files and one
 * numeric option (imgdiff, hot): one parser (tools/tinspect.c), each verb its own messages. */
#ifndef MP2_TINSPECT_ARGS_H
#define MP2_TINSPECT_ARGS_H

#include <stdint.h>

/* argv[0..argc): two operands (arguments not starting with '-', into files[]) and the option
 * OPT followed by a number LO..HI (into *val, left as it is when OPT is absent), in any order.
 * Returns 0; ARGS_BAD_VALUE when OPT's value is not such a number (*bad: the value);
 * ARGS_UNEXPECTED at the first other argument (*bad: it, OPT without a value included);
 * ARGS_COUNT when there are fewer than two operands (*bad: NULL). */
enum { ARGS_BAD_VALUE = 1, ARGS_UNEXPECTED, ARGS_COUNT };
int tinspect_two_files(int argc, char **argv, const char *opt, int64_t lo, int64_t hi,
                       long *val, const char *files[2], const char **bad);

#endif
