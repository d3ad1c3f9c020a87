/* test_router.c — the global router: exact delivery of a random permutation of 16K PEs, the
 * number of rounds for hand-computable patterns (identity, all-to-one, a known port conflict),
 * collisions and their deterministic winner, fetches, and out-of-range destinations. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <stdlib.h>
#include <string.h>

#include "mp2/net.h"
#include "mp2/pe.h"
#include "mp2/util.h"
#include "testutil.h"

typedef struct rig {
    mp2_machine m;
    mp2_net *n;
    uint32_t *dest, *val, *out;
    uint8_t *act;
} rig;

static void rig_init(rig *r, uint32_t nx, uint32_t ny)
{
    test_machine(&r->m, nx, ny);
    r->n = net_new(&r->m);
    r->dest = mp2_calloc(r->m.pes, 4);
    r->val = mp2_calloc(r->m.pes, 4);
    r->out = mp2_calloc(r->m.pes, 4);
    r->act = mp2_calloc(r->m.pes, 1);
    for (uint32_t p = 0; p < r->m.pes; p++) {
        r->act[p] = 1;
        r->val[p] = p * 7u + 1u;
        r->out[p] = 0xdeadu;
    }
}

static void rig_free(rig *r)
{
    net_free(r->n);
    free(r->dest);
    free(r->val);
    free(r->out);
    free(r->act);
}

/* Cluster (router port) of PE p on an nx-wide grid with 4x4 clusters. */
static uint32_t port(const mp2_machine *m, uint32_t p)
{
    return (p / m->nxproc / 4) * (m->nxproc / 4) + (p % m->nxproc) / 4;
}

static uint64_t round_cost(const mp2_machine *m) { return m->router_setup + 32; }

static void test_identity_16_rounds(void **state)
{
    (void)state;
    rig r;
    rig_init(&r, 128, 128);
    for (uint32_t p = 0; p < r.m.pes; p++)
        r.dest[p] = p;
    mp2_netstats st = {0};
    uint64_t cyc;
    uint32_t bad;
    assert_int_equal(rtr_send(r.n, r.out, r.dest, r.val, r.act, &cyc, &bad, &st), 0);
    assert_int_equal(st.router_rounds, 16); /* one per PE of a cluster */
    assert_int_equal(st.router_conflicts, 0);
    assert_int_equal(st.router_collisions, 0);
    assert_int_equal(cyc, r.m.cost[CLASS_RSEND] + 16 * round_cost(&r.m));
    for (uint32_t p = 0; p < r.m.pes; p++)
        assert_int_equal(r.out[p], r.val[p]);
    rig_free(&r);
}

static void test_random_permutation_16k(void **state)
{
    (void)state;
    rig r;
    rig_init(&r, 128, 128);
    uint32_t x = 2024;
    for (uint32_t p = 0; p < r.m.pes; p++)
        r.dest[p] = p;
    for (uint32_t p = r.m.pes - 1; p > 0; p--) { /* Fisher-Yates */
        uint32_t j = test_rand(&x) % (p + 1);
        uint32_t t = r.dest[p];
        r.dest[p] = r.dest[j];
        r.dest[j] = t;
    }
    mp2_netstats st = {0};
    uint64_t cyc;
    uint32_t bad;
    assert_int_equal(rtr_send(r.n, r.out, r.dest, r.val, r.act, &cyc, &bad, &st), 0);
    uint8_t *got = mp2_calloc(r.m.pes, 1);
    for (uint32_t p = 0; p < r.m.pes; p++) {
        assert_int_equal(r.out[r.dest[p]], r.val[p]); /* arrived at its destination */
        got[r.dest[p]]++;
    }
    for (uint32_t p = 0; p < r.m.pes; p++)
        assert_int_equal(got[p], 1); /* every value arrives exactly once */
    assert_int_equal(st.router_collisions, 0);
    assert_int_equal(st.router_words, r.m.pes);
    assert_true(st.router_rounds >= 16);  /* at least one per PE of a cluster */
    assert_true(st.router_conflicts > 0); /* a random pattern does collide at ports */
    assert_int_equal(cyc, r.m.cost[CLASS_RSEND] + st.router_rounds * round_cost(&r.m));
    free(got);
    rig_free(&r);
}

static void test_all_to_one(void **state)
{
    (void)state;
    rig r;
    rig_init(&r, 32, 32);
    for (uint32_t p = 0; p < r.m.pes; p++)
        r.dest[p] = 0;
    mp2_netstats st = {0};
    uint64_t cyc;
    uint32_t bad;
    assert_int_equal(rtr_send(r.n, r.out, r.dest, r.val, r.act, &cyc, &bad, &st), 0);
    assert_int_equal(st.router_rounds, 1024);      /* one round per sender */
    assert_int_equal(st.router_collisions, 1023);  /* 1023 senders lose the register */
    assert_int_equal(r.out[0], r.val[0]);          /* the lowest-numbered sender wins */
    assert_int_equal(r.out[1], 0xdeadu);
    rig_free(&r);
}

/* Clusters 0 and 1 both send all 16 of their PEs to distinct PEs of cluster 2: the destination
 * port takes one connection a round; port 0 wins the first 16 rounds (lower port number),
 * port 1 loses each of them, then sends in the next 16.  32 rounds, 16 conflicts. */
static void test_known_port_conflict(void **state)
{
    (void)state;
    rig r;
    rig_init(&r, 32, 32);
    uint32_t c2[16], k = 0;
    for (uint32_t p = 0; p < r.m.pes; p++)
        if (port(&r.m, p) == 2)
            c2[k++] = p;
    assert_int_equal(k, 16);
    uint32_t i0 = 0, i1 = 0;
    for (uint32_t p = 0; p < r.m.pes; p++) {
        r.act[p] = 0;
        if (port(&r.m, p) == 0) {
            r.act[p] = 1;
            r.dest[p] = c2[i0++ % 16];
        } else if (port(&r.m, p) == 1) {
            r.act[p] = 1;
            r.dest[p] = c2[i1++ % 16];
        }
    }
    mp2_netstats st = {0};
    uint64_t cyc;
    uint32_t bad;
    assert_int_equal(rtr_send(r.n, r.out, r.dest, r.val, r.act, &cyc, &bad, &st), 0);
    assert_int_equal(st.router_rounds, 32);
    assert_int_equal(st.router_conflicts, 16);
    assert_int_equal(st.router_collisions, 16); /* each cluster-2 PE gets two senders */
    rig_free(&r);
}

static void test_collision_winner(void **state)
{
    (void)state;
    rig r;
    rig_init(&r, 32, 32);
    for (uint32_t p = 0; p < r.m.pes; p++)
        r.act[p] = 0;
    r.act[9] = r.act[5] = r.act[700] = 1;
    r.dest[9] = 3;
    r.dest[5] = 3;
    r.dest[700] = 3;
    r.act[3] = 0; /* inactive destinations still receive */
    mp2_netstats st = {0};
    uint64_t cyc;
    uint32_t bad;
    assert_int_equal(rtr_send(r.n, r.out, r.dest, r.val, r.act, &cyc, &bad, &st), 0);
    assert_int_equal(r.out[3], r.val[5]);
    assert_int_equal(st.router_collisions, 2);
    assert_int_equal(st.router_words, 3);
    rig_free(&r);
}

static void test_fetch_and_faults(void **state)
{
    (void)state;
    rig r;
    rig_init(&r, 32, 32);
    for (uint32_t p = 0; p < r.m.pes; p++) {
        r.dest[p] = (p * 37u + 11u) % 1024u;
        r.act[p] = (uint8_t)(p % 3 != 0);
    }
    mp2_netstats st = {0};
    uint64_t cyc;
    uint32_t bad = 0;
    /* in place: the destination column is also the source column */
    for (uint32_t p = 0; p < r.m.pes; p++)
        r.out[p] = r.val[p];
    assert_int_equal(rtr_fetch(r.n, r.out, r.dest, r.out, r.act, &cyc, &bad, &st), 0);
    for (uint32_t p = 0; p < r.m.pes; p++)
        assert_int_equal(r.out[p], r.act[p] ? r.val[r.dest[p]] : r.val[p]);
    r.dest[17] = 1024; /* out of range */
    assert_int_equal(rtr_send(r.n, r.out, r.dest, r.val, r.act, &cyc, &bad, &st), -1);
    assert_int_equal(bad, 17);
    r.act[17] = 0; /* inactive PEs do not send, so their destination does not matter */
    assert_int_equal(rtr_send(r.n, r.out, r.dest, r.val, r.act, &cyc, &bad, &st), 0);
    rig_free(&r);
}

/* The arbitration of the model, written the direct way: every round visits every source port
 * in port order; each opens its oldest request whose destination port is still free; a port
 * whose oldest request is blocked counts a conflict.  The router must give exactly these
 * rounds and conflicts (it computes them without visiting blocked ports). */
static void reference_rounds(const mp2_machine *m, const uint32_t *dest, const uint8_t *act,
                             uint64_t *rounds, uint64_t *conflicts)
{
    uint32_t nports = m->pes / 16, pending = 0;
    uint32_t *len = mp2_calloc(nports, 4), *start = mp2_calloc(nports, 4);
    uint32_t *q = mp2_calloc(m->pes, 4), *busy = mp2_calloc(nports, 4);
    for (uint32_t p = 0; p < m->pes; p++)
        if (act[p])
            len[port(m, p)]++;
    for (uint32_t k = 0; k < nports; k++) {
        start[k] = pending;
        pending += len[k];
        len[k] = 0;
    }
    for (uint32_t p = 0; p < m->pes; p++)
        if (act[p]) {
            uint32_t k = port(m, p);
            q[start[k] + len[k]++] = port(m, dest[p]);
        }
    *rounds = *conflicts = 0;
    while (pending) {
        uint32_t tag = (uint32_t)++*rounds;
        for (uint32_t k = 0; k < nports; k++) {
            uint32_t *r = q + start[k], i = 0;
            while (i < len[k] && busy[r[i]] == tag)
                i++;
            if (i > 0)
                ++*conflicts;
            if (i < len[k]) {
                busy[r[i]] = tag;
                memmove(r + i, r + i + 1, (len[k] - i - 1) * 4);
                len[k]--;
                pending--;
            }
        }
    }
    free(len);
    free(start);
    free(q);
    free(busy);
}

/* Random patterns of every kind (uniform, hot spots, a few destination ports, sparse active
 * sets, all-to-one) on 1K and 4K PEs: the same rounds and conflicts as the reference. */
static void test_arbitration_matches_reference(void **state)
{
    (void)state;
    uint32_t x = 77;
    for (int trial = 0; trial < 120; trial++) {
        rig r;
        uint32_t nx = trial % 3 ? 32 : 64;
        rig_init(&r, nx, nx);
        uint32_t kind = (uint32_t)trial % 6, spots = 1 + test_rand(&x) % 8;
        for (uint32_t p = 0; p < r.m.pes; p++) {
            uint32_t v = test_rand(&x);
            switch (kind) {
            case 0: r.dest[p] = v % r.m.pes; break;
            case 1: r.dest[p] = v % 4 ? (v >> 8) % spots : v % r.m.pes; break;
            case 2: r.dest[p] = ((v >> 4) % spots) * 16 + v % 16; break;
            case 3: r.dest[p] = 0; break;
            case 4: r.dest[p] = (p + spots * 16) % r.m.pes; break;
            default: r.dest[p] = (v % spots) * 97 % r.m.pes; break;
            }
            r.dest[p] %= r.m.pes;
            r.act[p] = (uint8_t)(trial % 4 == 1 ? v % 5 == 0 : trial % 4 == 2 ? v % 2 : 1);
        }
        uint64_t want_rounds, want_conf, cyc;
        uint32_t bad;
        reference_rounds(&r.m, r.dest, r.act, &want_rounds, &want_conf);
        mp2_netstats st = {0};
        assert_int_equal(rtr_send(r.n, r.out, r.dest, r.val, r.act, &cyc, &bad, &st), 0);
        assert_int_equal(st.router_rounds, want_rounds);
        assert_int_equal(st.router_conflicts, want_conf);
        memset(&st, 0, sizeof st); /* the scratch is reused across operations */
        assert_int_equal(rtr_fetch(r.n, r.out, r.dest, r.val, r.act, &cyc, &bad, &st), 0);
        assert_int_equal(st.router_rounds, want_rounds);
        assert_int_equal(st.router_conflicts, want_conf);
        rig_free(&r);
    }
}

/* One scratch, a run of operations whose patterns repeat or change by one PE (its target moved
 * to another port, moved within its port, the PE made inactive, then the first pattern again):
 * every operation gives the reference's rounds and conflicts, so a remembered result is used
 * only for the same pattern. */
static void test_repeated_patterns(void **state)
{
    (void)state;
    rig r;
    rig_init(&r, 32, 32);
    uint32_t x = 5, *first = mp2_calloc(r.m.pes, 4);
    for (uint32_t p = 0; p < r.m.pes; p++)
        first[p] = r.dest[p] = (test_rand(&x) >> 4) % 48; /* three hot ports */
    for (int step = 0; step < 12; step++) {
        uint32_t p = test_rand(&x) % r.m.pes;
        switch (step % 6) {
        case 0: break;                                                   /* the same */
        case 1: r.dest[p] = (r.dest[p] + 16 * (1 + test_rand(&x) % 40)) % r.m.pes; break;
        case 2: r.dest[p] ^= 1; break;                                   /* same port */
        case 3: r.act[p] = 0; break;
        case 4: r.act[p] = 1; r.dest[p] = 0; break;
        default: memcpy(r.dest, first, r.m.pes * 4); memset(r.act, 1, r.m.pes); break;
        }
        uint64_t want_rounds, want_conf, cyc;
        uint32_t bad;
        reference_rounds(&r.m, r.dest, r.act, &want_rounds, &want_conf);
        mp2_netstats st = {0};
        if (step % 2)
            assert_int_equal(rtr_send(r.n, r.out, r.dest, r.val, r.act, &cyc, &bad, &st), 0);
        else
            assert_int_equal(rtr_fetch(r.n, r.out, r.dest, r.val, r.act, &cyc, &bad, &st), 0);
        assert_int_equal(st.router_rounds, want_rounds);
        assert_int_equal(st.router_conflicts, want_conf);
    }
    free(first);
    rig_free(&r);
}

/* All-to-one on a million PEs (65,536 ports of 16): the destination port takes one message a
 * round, port 0 drains first, every other live port is blocked in every round:
 * 2^20 rounds and 16 * Q(Q-1)/2 conflicts for Q = 65,536 ports.  The direct arbitration
 * visits every live port in every round (about 3.4e10 visits); this must stay fast. */
static void test_all_to_one_1m(void **state)
{
    (void)state;
    rig r;
    rig_init(&r, 1024, 1024);
    for (uint32_t p = 0; p < r.m.pes; p++)
        r.dest[p] = 12345;
    mp2_netstats st = {0};
    uint64_t cyc;
    uint32_t bad;
    assert_int_equal(rtr_send(r.n, r.out, r.dest, r.val, r.act, &cyc, &bad, &st), 0);
    uint64_t q = 65536;
    assert_int_equal(st.router_rounds, 1u << 20);
    assert_int_equal(st.router_conflicts, 16 * q * (q - 1) / 2);
    assert_int_equal(st.router_collisions, (1u << 20) - 1);
    assert_int_equal(r.out[12345], r.val[0]);
    rig_free(&r);
}

/* rstx32 to overlapping unaligned words of one PE: per byte the lowest-numbered sender wins,
 * and a sender that loses any byte counts one collision (it writes the bytes it won). */
static void test_store_overlap(void **state)
{
    (void)state;
    rig r;
    rig_init(&r, 32, 32);
    uint32_t *addr = mp2_calloc(r.m.pes, 4);
    mp2_pe pe;
    pe_init(&pe, &r.m);
    const uint32_t *hw = pe.hw;
    uint8_t mem7[16], mem8[16];
    for (uint32_t p = 0; p < r.m.pes; p++)
        r.act[p] = 0;
    r.act[1] = r.act[3] = r.act[9] = r.act[12] = 1;
    r.dest[1] = r.dest[3] = r.dest[9] = 7;
    r.dest[12] = 8;
    addr[1] = 5;   /* bytes 5..8 */
    addr[3] = 0;   /* bytes 0..3 */
    addr[9] = 2;   /* bytes 2..5: 2, 3 lost to PE 3, 5 lost to PE 1, 4 won */
    addr[12] = 1;  /* another PE: no overlap */
    r.val[1] = 0x33333333u;
    r.val[3] = 0x11111111u;
    r.val[9] = 0x22222222u;
    r.val[12] = 0x44444444u;
    mp2_netstats st = {0};
    uint64_t cyc;
    uint32_t bad;
    int kind;
    assert_int_equal(rtr_store(r.n, &pe, 4, r.dest, addr, 0, r.val, r.act, &cyc, &bad, &kind,
                               &st), 0);
    static const uint8_t want[10] = {0x11, 0x11, 0x11, 0x11, 0x22, 0x33, 0x33, 0x33, 0x33, 0};
    pe_read(&pe, 7, 0, mem7, sizeof mem7);
    pe_read(&pe, 8, 0, mem8, sizeof mem8);
    assert_memory_equal(mem7, want, sizeof want);
    assert_int_equal(mem8[1], 0x44);
    assert_int_equal(st.router_collisions, 1);
    assert_int_equal(hw[7], 9);
    /* the same address: the lower sender wins every byte, the higher one counts */
    addr[9] = 5;
    memset(&st, 0, sizeof st);
    assert_int_equal(rtr_store(r.n, &pe, 4, r.dest, addr, 0, r.val, r.act, &cyc, &bad, &kind,
                               &st), 0);
    pe_read(&pe, 7, 0, mem7, sizeof mem7);
    assert_memory_equal(mem7 + 5, "\x33\x33\x33\x33", 4);
    assert_int_equal(mem7[4], 0x22); /* from before: nobody wrote it this time */
    assert_int_equal(st.router_collisions, 1);
    free(addr);
    pe_free(&pe);
    rig_free(&r);
}

/* Many senders to few targets at overlapping unaligned addresses (groups of 1 to over 100
 * senders, both of rtr_store's ways of keeping the bytes written), against the rule worked
 * out byte by byte here: per byte the lowest sender wins; a sender losing any byte counts one
 * collision; the high-water mark is one past the highest byte written. */
static void test_store_groups(void **state)
{
    (void)state;
    rig r;
    rig_init(&r, 32, 32);
    const uint32_t P = r.m.pes, T = 24, SPAN = 16;
    uint32_t *addr = mp2_calloc(P, 4), seed = 12345;
    mp2_pe pe;
    pe_init(&pe, &r.m);
    uint8_t *want = mp2_calloc((size_t)T * SPAN, 1);
    uint32_t *owner = mp2_malloc((size_t)T * SPAN * 4), want_hw[24] = {0};
    for (size_t i = 0; i < (size_t)T * SPAN; i++)
        owner[i] = UINT32_MAX;
    uint64_t want_coll = 0;
    for (uint32_t p = 0; p < P; p++) {
        seed = seed * 1103515245u + 12345u;
        const uint32_t k = (seed >> 8) % 64;
        /* targets 0..23, the low ones far more often: groups from 1 to over 100 senders */
        r.act[p] = (seed >> 20) % 3 != 0;
        r.dest[p] = k < 40 ? k % 4 : k < 56 ? 4 + k % 8 : 12 + k % 12;
        addr[p] = (seed >> 14) % (SPAN - 3);
        r.val[p] = seed ^ (p * 0x9e3779b9u);
    }
    for (uint32_t p = 0; p < P; p++) {
        if (!r.act[p])
            continue;
        const uint32_t t = r.dest[p];
        int lost = 0;
        uint32_t top = 0;
        for (uint32_t b = 0; b < 4; b++) {
            const size_t at = (size_t)t * SPAN + addr[p] + b;
            if (owner[at] != UINT32_MAX) {
                lost = 1;
                continue;
            }
            owner[at] = p;
            want[at] = (uint8_t)(r.val[p] >> (8 * b));
            top = addr[p] + b + 1;
        }
        want_coll += (uint64_t)lost;
        if (top > want_hw[t])
            want_hw[t] = top;
    }
    mp2_netstats st = {0};
    uint64_t cyc;
    uint32_t bad;
    int kind;
    assert_int_equal(rtr_store(r.n, &pe, 4, r.dest, addr, 0, r.val, r.act, &cyc, &bad, &kind,
                               &st), 0);
    for (uint32_t t = 0; t < T; t++) {
        uint8_t got[16];
        pe_read(&pe, t, 0, got, SPAN);
        assert_memory_equal(got, want + (size_t)t * SPAN, SPAN);
        assert_int_equal(pe.hw[t], want_hw[t]);
    }
    assert_int_equal(st.router_collisions, want_coll);
    assert_true(want_coll > 100);
    free(addr);
    free(want);
    free(owner);
    pe_free(&pe);
    rig_free(&r);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_identity_16_rounds),
        cmocka_unit_test(test_random_permutation_16k),
        cmocka_unit_test(test_all_to_one),
        cmocka_unit_test(test_known_port_conflict),
        cmocka_unit_test(test_collision_winner),
        cmocka_unit_test(test_fetch_and_faults),
        cmocka_unit_test(test_arbitration_matches_reference),
        cmocka_unit_test(test_repeated_patterns),
        cmocka_unit_test(test_all_to_one_1m),
        cmocka_unit_test(test_store_overlap),
        cmocka_unit_test(test_store_groups),
    };
    return cmocka_run_group_tests_name("router", tests, NULL, NULL);
}
