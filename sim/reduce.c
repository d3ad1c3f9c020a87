/* reduce.c — the reduction network: global OR, sums, max/min, count, first and the parallel
 * prefix, over the active PEs, as a log-depth tree.
 *
 * Timing: cost.reduce + reduce.setup + reduce.step * ceil(log2(pes)) for a reduction;
 *         cost.scan + reduce.setup + 2 * scan.step * ceil(log2(pes)) for a scan (up and down
 *         sweeps).
 * f32 sums are a pairwise tree over PE positions: level 1 combines PEs 2k and 2k+1, level 2
 * the pairs, and so on; an inactive PE is an absent leaf (not +0), so a pair with one active
 * member passes it up unchanged.  The result depends only on the active values and their PE
 * numbers. */
#include <math.h>
#include <string.h>

#include "mp2/util.h"
#include "net_internal.h"

/* Pairwise f32 sum over positions [0, n): levels combine neighbours 2k and 2k+1. */
static float tree_sum(mp2_net *nt, const uint32_t *v, const uint8_t *active, uint32_t n)
{
    float *b = nt->fbuf;
    uint8_t *h = nt->fhave;
    for (uint32_t p = 0; p < n; p++) {
        h[p] = active[p] ? 1 : 0;
        b[p] = active[p] ? net_as_f(v[p]) : 0.0f;
    }
    net_f32_tree(b, h, n);
    return h[0] ? b[0] : 0.0f;
}

uint32_t red_reduce(mp2_net *n, mp2_opcode op, const uint32_t *v, const uint8_t *active,
                    uint64_t *cycles, mp2_netstats *st)
{
    const mp2_machine *m = n->m;
    uint32_t pes = m->pes;
    uint32_t r = 0;
    /* the integer folds without branches (an inactive PE's word masked to 0), so that the
     * compiler vectorizes them */
    switch (op) {
    case OP_gor:
        for (uint32_t p = 0; p < pes; p++)
            r |= v[p] & (0u - (active[p] != 0));
        break;
    case OP_radd:
        for (uint32_t p = 0; p < pes; p++)
            r += v[p] & (0u - (active[p] != 0));
        break;
    case OP_raddf:
        r = net_as_u(tree_sum(n, v, active, pes));
        break;
    case OP_rmax:
    case OP_rmin: {
        int32_t best = op == OP_rmax ? INT32_MIN : INT32_MAX;
        for (uint32_t p = 0; p < pes; p++)
            if (active[p]) {
                int32_t x = (int32_t)v[p];
                if (op == OP_rmax ? x > best : x < best)
                    best = x;
            }
        r = (uint32_t)best;
        break;
    }
    case OP_rmaxf:
    case OP_rminf: {
        /* the fmin/fmax of isa.def folded in PE order from the empty-set value: NaNs are
         * skipped, so the result is the extreme of the active non-NaN values (-0 < +0),
         * and the empty value when there is none */
        uint32_t best = net_as_u(op == OP_rmaxf ? -INFINITY : INFINITY);
        for (uint32_t p = 0; p < pes; p++)
            if (active[p])
                best = op == OP_rmaxf ? isa_fmax(best, v[p]) : isa_fmin(best, v[p]);
        r = best;
        break;
    }
    case OP_count:
        for (uint32_t p = 0; p < pes; p++)
            r += (active[p] != 0) & (v[p] != 0);
        break;
    case OP_first:
        for (uint32_t p = 0; p < pes; p++)
            if (active[p]) {
                r = v[p];
                break;
            }
        break;
    default:
        MP2_ASSERT(!"red_reduce: not a reduction opcode");
    }
    *cycles = red_charge(n, st);
    return r;
}

uint64_t red_charge(mp2_net *n, mp2_netstats *st)
{
    const mp2_machine *m = n->m;
    uint64_t c = m->cost[CLASS_REDUCE] + m->reduce_setup +
                 (uint64_t)m->reduce_step * net_log2_ceil(m->pes);
    if (st)
        st->reduce_cycles += c;
    return c;
}

uint64_t red_scanadd(mp2_net *n, uint32_t *dst, const uint32_t *src, const uint8_t *active,
                     mp2_netstats *st)
{
    const mp2_machine *m = n->m;
    uint32_t acc = 0;
    memcpy(n->tmp, src, (size_t)m->pes * sizeof *src);
    for (uint32_t p = 0; p < m->pes; p++)
        if (active[p]) {
            acc += n->tmp[p];
            dst[p] = acc;
        }
    uint64_t c = m->cost[CLASS_SCAN] + m->reduce_setup +
                 2ull * m->scan_step * net_log2_ceil(m->pes);
    if (st)
        st->reduce_cycles += c;
    return c;
}
