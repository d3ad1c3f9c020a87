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

/* The rig on a grid of cx x cy clusters. */
/* A 32 x 32 rig with its PE memory, the first `bytes` of every PE materialised (0: none). */
static void rig_with_pe(rig *r, mp2_pe *pe, uint32_t bytes)
{
    rig_init(r, 32, 32);
    pe_init(pe, &r->m);
    if (bytes)
        pe_materialise_bytes(pe, 0, bytes);
}

static void rig_init_clusters(rig *r, uint32_t nx, uint32_t ny, uint32_t cx, uint32_t cy)
{
    rig_init(r, nx, ny);
    net_free(r->n);
    r->m.cluster_x = cx;
    r->m.cluster_y = cy;
    r->n = net_new(&r->m);
}

/* Cluster (router port) of PE p: clusters of cluster_x x cluster_y PEs, numbered row-major. */
static uint32_t port(const mp2_machine *m, uint32_t p)
{
    const uint32_t cx = m->cluster_x, cy = m->cluster_y;
    return (p / m->nxproc / cy) * (m->nxproc / cx) + (p % m->nxproc) / cx;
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

/* A PE-memory load's round carries the address out and the loaded bytes back: on a
 * permutation (16 rounds) rldx8 costs 16 x (setup + 8 + address bits), rldx32 24 bits more
 * per round. */
static void test_load_bits(void **state)
{
    (void)state;
    rig r;
    mp2_pe pe;
    rig_with_pe(&r, &pe, 64);
    const uint32_t P = r.m.pes;
    uint32_t *addr = mp2_calloc(P, 4), abits = 0;
    while ((1u << abits) < r.m.pmem_bytes)
        abits++;
    for (uint32_t p = 0; p < P; p++) {
        r.dest[p] = (p + 16) % P; /* the next cluster's PE: a permutation, 16 rounds */
        *pe_byte(&pe, p, 5) = (uint8_t)p;
    }
    static const unsigned widths[2] = {1, 4};
    for (int w = 0; w < 2; w++) {
        mp2_netstats st = {0};
        uint64_t cyc;
        uint32_t bad;
        int kind;
        assert_int_equal(rtr_load(r.n, &pe, widths[w], r.out, r.dest, addr, 5, r.act, &cyc,
                                  &bad, &kind, &st), 0);
        assert_int_equal(st.router_rounds, 16);
        assert_int_equal(cyc, r.m.cost[CLASS_RFETCH] +
                                  16 * (r.m.router_setup + 8 * widths[w] + abits));
        if (widths[w] == 1)
            for (uint32_t p = 0; p < P; p++)
                assert_int_equal(r.out[p], (uint8_t)r.dest[p]);
    }
    free(addr);
    pe_free(&pe);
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
    uint32_t nports = m->pes / (m->cluster_x * m->cluster_y), pending = 0;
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

/* A send (fetch: a fetch) along r->dest under r->act: its rounds and conflicts must be the
 * reference arbitration's.  Returns the rounds, the conflicts in *conflicts (may be NULL). */
static uint64_t route_as_reference(rig *r, int fetch, uint64_t *conflicts)
{
    uint64_t want_rounds, want_conf, cyc;
    uint32_t bad;
    reference_rounds(&r->m, r->dest, r->act, &want_rounds, &want_conf);
    mp2_netstats st = {0};
    assert_int_equal(fetch ? rtr_fetch(r->n, r->out, r->dest, r->val, r->act, &cyc, &bad, &st)
                           : rtr_send(r->n, r->out, r->dest, r->val, r->act, &cyc, &bad, &st),
                     0);
    assert_int_equal(st.router_rounds, want_rounds);
    assert_int_equal(st.router_conflicts, want_conf);
    if (conflicts)
        *conflicts = st.router_conflicts;
    return st.router_rounds;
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
        route_as_reference(&r, 0, NULL);
        route_as_reference(&r, 1, NULL); /* the scratch is reused across operations */
        rig_free(&r);
    }
}

/* One scratch, a run of patterns whose rounds go up and down across 64, 128 and 256 (the
 * arbitration by ports tries as many words of rounds as the last pattern needed, then more,
 * then arbitrates round by round): every one gives the reference's rounds and conflicts. */
static void test_arbitration_rounds_words(void **state)
{
    (void)state;
    rig r;
    rig_init(&r, 32, 32);
    /* 0: any destination; h: the PEs' requests spread over h hot destination ports */
    static const uint32_t hot[] = {0, 10, 5, 3, 0, 8, 2, 10, 0, 1, 5, 0};
    uint32_t x = 99, seen = 0;
    for (size_t k = 0; k < sizeof hot / sizeof hot[0]; k++) {
        for (uint32_t p = 0; p < r.m.pes; p++) {
            const uint32_t v = test_rand(&x);
            r.dest[p] = hot[k] ? ((v >> 4) % hot[k]) * 5 * 16 % r.m.pes + v % 16 : v % r.m.pes;
            r.act[p] = (uint8_t)(k % 3 == 2 ? v % 3 != 0 : 1);
        }
        const uint64_t rounds = route_as_reference(&r, 0, NULL);
        seen |= 1u << (rounds <= 64 ? 0 : rounds <= 128 ? 1 : rounds <= 256 ? 2 : 3);
    }
    assert_int_equal(seen, 15); /* patterns of each size were arbitrated */
    rig_free(&r);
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

/* The patterns the router keeps (the last 8 arbitrated): ten patterns, then the same ten
 * again (the first two were replaced by then), then the last eight once more, and two
 * patterns whose look-up hashes are the same but whose results differ (PE 0 to port 0 and
 * PE 1 to port 1, or PE 0 to port 3 and PE 1 to port 0, with PE 4 to port 0 in both: one
 * conflict, or none).  Every operation gives the reference's rounds and conflicts. */
static void test_pattern_cache(void **state)
{
    (void)state;
    rig r;
    rig_init(&r, 32, 32);
    const uint32_t P = r.m.pes;
    uint32_t x = 11, *pat = mp2_calloc((size_t)P * 12, 4);
    for (uint32_t k = 0; k < 10; k++)
        for (uint32_t p = 0; p < P; p++)
            pat[(size_t)k * P + p] =
                k % 2 ? test_rand(&x) % P : (test_rand(&x) >> 3) % (32 * k + 32);
    /* the pair: the look-up hash is sum (port + 1) * (2p + 1), 1*1 + 2*3 = 4*1 + 1*3 */
    uint32_t *a = pat + (size_t)10 * P, *b = pat + (size_t)11 * P;
    assert_int_equal(port(&r.m, 4), 1);
    assert_int_equal(port(&r.m, 12), 3);
    a[0] = 0, a[1] = 4, a[4] = 0;
    b[0] = 12, b[1] = 0, b[4] = 0;
    static const uint32_t order[] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9,
                                     2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 10, 11};
    uint64_t conf_pair[2] = {0};
    for (size_t i = 0; i < sizeof order / sizeof *order; i++) {
        const uint32_t k = order[i];
        memcpy(r.dest, pat + (size_t)k * P, (size_t)P * 4);
        for (uint32_t p = 0; p < P; p++)
            r.act[p] = k < 10 || p == 0 || p == 1 || p == 4;
        uint64_t conf;
        route_as_reference(&r, 1, &conf);
        if (k >= 10)
            conf_pair[k - 10] = conf;
    }
    assert_int_equal(conf_pair[0], 1);
    assert_int_equal(conf_pair[1], 0);
    free(pat);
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
static void store_groups(unsigned W)
{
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
        for (uint32_t b = 0; b < W; b++) {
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
    assert_int_equal(rtr_store(r.n, &pe, W, r.dest, addr, 0, r.val, r.act, &cyc, &bad, &kind,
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

/* ... for stores of 1 to 4 bytes (rstx32 stores 4; the model takes any width up to a word) */
static void test_store_groups(void **state)
{
    (void)state;
    for (unsigned w = 1; w <= 4; w++)
        store_groups(w);
}

/* Clusters of 2x2, 8x8 (64 PEs: every bit of a port's request mask) and 16x8 (more PEs than a
 * mask holds) on 4K PEs, patterns of every kind: the same rounds and conflicts as the
 * reference. */
static void test_arbitration_cluster_shapes(void **state)
{
    (void)state;
    static const uint32_t shape[3][2] = {{2, 2}, {8, 8}, {16, 8}};
    uint32_t x = 91;
    for (int trial = 0; trial < 36; trial++) {
        rig r;
        const uint32_t *c = shape[trial % 3];
        rig_init_clusters(&r, 64, 64, c[0], c[1]);
        const uint32_t kind = (uint32_t)(trial / 3) % 4, spots = 1 + test_rand(&x) % 6;
        for (uint32_t p = 0; p < r.m.pes; p++) {
            uint32_t v = test_rand(&x);
            switch (kind) {
            case 0: r.dest[p] = v % r.m.pes; break;
            case 1: r.dest[p] = v % 4 ? (v >> 8) % spots : v % r.m.pes; break;
            case 2: r.dest[p] = p; break;
            default: r.dest[p] = (p * 67u + spots) % r.m.pes; break;
            }
            r.act[p] = (uint8_t)(trial % 2 ? v % 3 != 0 : 1);
        }
        uint64_t want_rounds, want_conf, cyc;
        uint32_t bad;
        reference_rounds(&r.m, r.dest, r.act, &want_rounds, &want_conf);
        mp2_netstats st = {0};
        assert_int_equal(rtr_send(r.n, r.out, r.dest, r.val, r.act, &cyc, &bad, &st), 0);
        assert_int_equal(st.router_rounds, want_rounds);
        assert_int_equal(st.router_conflicts, want_conf);
        rig_free(&r);
    }
}

/* A store, worked out byte by byte: per byte the lowest active sender wins; a sender losing
 * any byte counts one collision; the high-water mark of a target rises to one past the
 * highest byte written.  mem is pes x bytes. */
static void reference_store(const mp2_machine *m, uint32_t bytes, unsigned width,
                            const uint32_t *dest, const uint32_t *addr, uint32_t imm,
                            const uint32_t *val, const uint8_t *act, uint8_t *mem,
                            uint32_t *hw, uint64_t *coll)
{
    uint8_t *taken = mp2_calloc((size_t)m->pes * bytes, 1);
    for (uint32_t p = 0; p < m->pes; p++) {
        if (!act[p])
            continue;
        const uint32_t t = dest[p], a = addr[p] + imm;
        int lost = 0;
        for (unsigned b = 0; b < width; b++) {
            const size_t at = (size_t)t * bytes + a + b;
            if (taken[at]) {
                lost = 1;
                continue;
            }
            taken[at] = 1;
            mem[at] = (uint8_t)(val[p] >> (8 * b));
            if (hw[t] < a + b + 1)
                hw[t] = a + b + 1;
        }
        *coll += (uint64_t)lost;
    }
    free(taken);
}

/* Runs of stores on one array and one router, each against the reference: permutations
 * (every target one sender), mixed groups (two to a few senders), hot targets (groups far
 * over 16 senders), all-to-one; widths 1, 2 and 4; addresses over many units of PE memory,
 * some across a unit's end; sparse active sets; and the value column shared with the address
 * or the target column.  Every PE's memory, every high-water mark, the collisions, words,
 * rounds and conflicts must be the reference's. */
/* One store checked against the reference (want, want_hw: every PE's memory and high-water
 * mark so far, updated): memory, high-water marks, collisions, words, rounds and conflicts.
 * Returns its collisions. */
static uint64_t store_and_check(rig *r, mp2_pe *pe, uint32_t BYTES, unsigned width,
                                const uint32_t *addr, uint32_t imm, const uint32_t *val,
                                uint8_t *want, uint32_t *want_hw, uint8_t *got)
{
    const uint32_t P = r->m.pes;
    uint64_t want_coll = 0, want_rounds, want_conf, cyc;
    reference_store(&r->m, BYTES, width, r->dest, addr, imm, val, r->act, want, want_hw,
                    &want_coll);
    reference_rounds(&r->m, r->dest, r->act, &want_rounds, &want_conf);
    mp2_netstats st = {0};
    uint32_t bad, words = 0;
    int bkind;
    assert_int_equal(rtr_store(r->n, pe, width, r->dest, addr, imm, val, r->act, &cyc, &bad,
                               &bkind, &st), 0);
    for (uint32_t p = 0; p < P; p++) {
        words += r->act[p];
        pe_read(pe, p, 0, got, BYTES);
        assert_memory_equal(got, want + (size_t)p * BYTES, BYTES);
        assert_int_equal(pe->hw[p], want_hw[p]);
    }
    assert_int_equal(st.router_collisions, want_coll);
    assert_int_equal(st.router_words, words);
    assert_int_equal(st.router_rounds, want_rounds);
    assert_int_equal(st.router_conflicts, want_conf);
    return want_coll;
}

/* Random stores (permutations, groups, hot targets, all to one; aligned, straddling and
 * overlapping addresses; partial E-bits; aliased columns) give the reference's memory,
 * high-water marks and counts; with `threads` host threads (1: none) as with none. */
static void store_matches_reference(unsigned threads)
{
    rig r;
    rig_init(&r, 32, 32);
    if (threads > 1)
        net_set_workers(r.n, thread_run, &threads, threads);
    const uint32_t P = r.m.pes, BYTES = 1024;
    r.m.pmem_bytes = BYTES;
    mp2_pe pe;
    pe_init(&pe, &r.m);
    uint32_t *addr = mp2_calloc(P, 4), *perm = mp2_calloc(P, 4), *want_hw = mp2_calloc(P, 4);
    uint8_t *want = mp2_calloc((size_t)P * BYTES, 1), *got = mp2_calloc(BYTES, 1);
    uint32_t x = 4242;
    for (int step = 0; step < 40; step++) {
        static const unsigned widths[3] = {1, 2, 4};
        const unsigned width = widths[step % 3];
        const uint32_t kind = (uint32_t)(step / 3) % 5, imm = step % 4 ? 0 : 8;
        for (uint32_t p = 0; p < P; p++)
            perm[p] = p;
        for (uint32_t p = P - 1; p > 0; p--) {
            const uint32_t j = test_rand(&x) % (p + 1), t = perm[p];
            perm[p] = perm[j];
            perm[j] = t;
        }
        for (uint32_t p = 0; p < P; p++) {
            const uint32_t v = test_rand(&x);
            switch (kind) {
            case 0: r.dest[p] = perm[p]; break;                       /* a permutation */
            case 1: r.dest[p] = perm[p / 3 * 3]; break;               /* groups of three */
            case 2: r.dest[p] = v % 8 ? perm[p] : (v >> 8) % 5; break; /* hot targets */
            case 3: r.dest[p] = 77; break;                            /* all to one */
            default: r.dest[p] = perm[p] % 200; break;               /* about five each */
            }
            /* anywhere, or a few bytes below a unit's end (straddling it), or one word */
            const uint32_t w = test_rand(&x), lim = BYTES - imm - width + 1;
            addr[p] = w % 3 == 0 ? w % lim
                    : w % 3 == 1 ? ((w >> 4) % (BYTES / 64 - 1)) * 64 + 61 + (w >> 12) % 3
                                 : 128 + (w >> 8) % 6;
            if (addr[p] >= lim)
                addr[p] = lim - 1;
            r.act[p] = (uint8_t)(step % 4 == 3 ? v % 4 == 0 : step % 4 == 2 ? (v >> 3) % 2 : 1);
            r.val[p] = test_rand(&x);
        }
        const uint32_t *val = r.val;
        if (step % 7 == 5) {
            val = addr; /* the value column is the address column */
        } else if (step % 7 == 6) {
            val = r.dest;
        }
        const uint64_t want_coll = store_and_check(&r, &pe, BYTES, width, addr, imm, val, want,
                                                   want_hw, got);
        if (kind == 2 || kind == 3)
            assert_true(want_coll > 0);
        if (kind == 0)
            assert_int_equal(want_coll, 0);
        /* The same columns again (the plan of the last store holds): other values, at the same
         * offset or 5 bytes lower (the units cut elsewhere).  Then one sender's address moved,
         * then one PE's E-bit flipped: a new plan each. */
        for (uint32_t p = 0; p < P; p++)
            r.val[p] = test_rand(&x);
        const uint32_t imm2 = imm ? imm - 5 : 0;
        assert_int_equal(store_and_check(&r, &pe, BYTES, width, addr, imm2, r.val, want,
                                         want_hw, got), want_coll);
        const uint32_t q = test_rand(&x) % P;
        addr[q] = r.act[q] && addr[q] > 0 ? addr[q] - 1 : addr[q];
        (void)store_and_check(&r, &pe, BYTES, width, addr, imm2, r.val, want, want_hw, got);
        r.act[q] = !r.act[q];
        (void)store_and_check(&r, &pe, BYTES, width, addr, imm2, r.val, want, want_hw, got);
    }
    free(addr);
    free(perm);
    free(want_hw);
    free(want);
    free(got);
    pe_free(&pe);
    rig_free(&r);
}

static void test_store_matches_reference(void **state)
{
    (void)state;
    store_matches_reference(1);
}

static void test_store_threads(void **state)
{
    (void)state;
    store_matches_reference(3);
}

/* Loads of 1, 2 and 4 bytes (straddling units too) under partial E-bits on three host
 * threads: the same registers, rounds and conflicts as without threads, and a fault at a
 * high PE reported at the lowest bad PE, the destination register untouched. */
static void test_load_threads(void **state)
{
    (void)state;
    rig a, b;
    mp2_pe pa, pb;
    const uint32_t BYTES = 512;
    unsigned threads = 3;
    rig_with_pe(&a, &pa, 0);
    rig_with_pe(&b, &pb, 0);
    net_set_workers(b.n, thread_run, &threads, threads);
    const uint32_t P = a.m.pes;
    uint32_t *addr = mp2_calloc(P, 4), *untouched = mp2_calloc(P, 4), x = 99;
    memset(untouched, 0x5a, P * 4);
    pe_materialise_bytes(&pa, 0, BYTES);
    pe_materialise_bytes(&pb, 0, BYTES);
    for (uint32_t p = 0; p < P; p++)
        for (uint32_t k = 0; k < BYTES; k++) {
            const uint8_t v = (uint8_t)test_rand(&x);
            *pe_byte(&pa, p, k) = v;
            *pe_byte(&pb, p, k) = v;
        }
    for (int step = 0; step < 12; step++) {
        static const unsigned widths[3] = {1, 2, 4};
        const unsigned width = widths[step % 3];
        for (uint32_t p = 0; p < P; p++) {
            const uint32_t v = test_rand(&x);
            a.dest[p] = step % 2 ? v % P : (p * 37 + 11) % P;
            addr[p] = step % 4 == 1 ? 62 + v % 3 : (v >> 8) % (BYTES - 4);
            a.act[p] = b.act[p] = (uint8_t)(step % 3 == 2 ? v % 3 != 0 : 1);
        }
        const int fault = step == 11; /* two bad PEs in different ranges */
        if (fault) {
            a.dest[P - 5] = P + 1;
            addr[P / 2 + 3] = 1u << 20; /* past PE memory */
            a.act[P - 5] = b.act[P - 5] = a.act[P / 2 + 3] = b.act[P / 2 + 3] = 1;
        }
        uint64_t ca = 0, cb = 0;
        uint32_t bada = 0, badb = 0;
        int ka = 0, kb = 0;
        mp2_netstats sa = {0}, sb = {0};
        memset(a.out, 0x5a, P * 4);
        memset(b.out, 0x5a, P * 4);
        const int ra = rtr_load(a.n, &pa, width, a.out, a.dest, addr, 0, a.act, &ca, &bada, &ka, &sa);
        const int rb = rtr_load(b.n, &pb, width, b.out, a.dest, addr, 0, b.act, &cb, &badb, &kb, &sb);
        assert_int_equal(ra, fault ? -1 : 0);
        assert_int_equal(rb, ra);
        assert_memory_equal(a.out, b.out, P * 4);
        assert_memory_equal(&sa, &sb, sizeof sa);
        if (fault) {
            assert_int_equal(bada, P / 2 + 3);
            assert_int_equal(badb, bada);
            assert_int_equal(ka, 2);
            assert_int_equal(kb, 2);
            assert_memory_equal(b.out, untouched, P * 4);
        } else {
            assert_int_equal(cb, ca);
            assert_true(sa.router_rounds > 0);
        }
    }
    free(addr);
    free(untouched);
    pe_free(&pa);
    pe_free(&pb);
    rig_free(&a);
    rig_free(&b);
}

/* A load or fetch into the column it reads its targets or addresses from, and a send into
 * the column of its targets or values: every PE gets what the columns held before the
 * operation. */
static void test_aliased_columns(void **state)
{
    (void)state;
    rig r;
    mp2_pe pe;
    rig_with_pe(&r, &pe, 256);
    const uint32_t P = r.m.pes;
    for (uint32_t p = 0; p < P; p++)
        for (uint32_t a = 0; a < 256; a++)
            *pe_byte(&pe, p, a) = (uint8_t)(p * 31u + a * 7u);
    uint32_t x = 99, *col = mp2_calloc(P, 4), *t0 = mp2_calloc(P, 4), *a0 = mp2_calloc(P, 4);
    uint32_t *want = mp2_calloc(P, 4);
    for (int which = 0; which < 2; which++) {
        for (uint32_t p = 0; p < P; p++) {
            t0[p] = test_rand(&x) % P;
            a0[p] = test_rand(&x) % 250;
            r.act[p] = (uint8_t)(p % 5 != 0);
        }
        /* load: dst is the target column (which 0) or the address column (which 1) */
        memcpy(col, which ? a0 : t0, P * 4);
        const uint32_t *src = which ? t0 : col, *addr = which ? col : a0;
        for (uint32_t p = 0; p < P; p++) {
            uint32_t v = 0;
            pe_read(&pe, t0[p], a0[p] + 2, &v, 4);
            want[p] = r.act[p] ? v : col[p];
        }
        uint64_t cyc;
        uint32_t bad;
        int kind;
        mp2_netstats st = {0};
        assert_int_equal(rtr_load(r.n, &pe, 4, col, src, addr, 2, r.act, &cyc, &bad, &kind,
                                  &st), 0);
        assert_memory_equal(col, want, P * 4);
        /* fetch into the target column */
        memcpy(col, t0, P * 4);
        for (uint32_t p = 0; p < P; p++)
            want[p] = r.act[p] ? r.val[t0[p]] : t0[p];
        assert_int_equal(rtr_fetch(r.n, col, col, r.val, r.act, &cyc, &bad, &st), 0);
        assert_memory_equal(col, want, P * 4);
        /* send into the target column (which 0) or the value column (which 1): the lowest
         * sender to a PE wins it */
        memcpy(col, which ? r.val : t0, P * 4);
        const uint32_t *dest = which ? t0 : col, *val = which ? col : r.val;
        memcpy(want, col, P * 4);
        uint8_t *hit = mp2_calloc(P, 1);
        for (uint32_t p = 0; p < P; p++)
            if (r.act[p] && !hit[t0[p]]) {
                hit[t0[p]] = 1;
                want[t0[p]] = r.val[p];
            }
        free(hit);
        assert_int_equal(rtr_send(r.n, col, dest, val, r.act, &cyc, &bad, &st), 0);
        assert_memory_equal(col, want, P * 4);
    }
    free(col);
    free(t0);
    free(a0);
    free(want);
    pe_free(&pe);
    rig_free(&r);
}

/* An operation that faults part way through its PEs has written part of its pattern over the
 * remembered one: the next operation whose pattern is that mix (the faulting one's first PEs,
 * the one before's others) must be arbitrated, not given the remembered result.  For every
 * kind of operation, and both faults of the memory ones. */
static void test_fault_forgets_pattern(void **state)
{
    (void)state;
    rig r;
    rig_init(&r, 32, 32);
    const uint32_t P = r.m.pes, CUT = 500;
    mp2_pe pe;
    pe_init(&pe, &r.m);
    uint32_t x = 17, *p1 = mp2_calloc(P, 4), *mix = mp2_calloc(P, 4), *addr = mp2_calloc(P, 4);
    for (uint32_t p = 0; p < P; p++) {
        p1[p] = test_rand(&x) % P;
        mix[p] = p < CUT ? 3 : p1[p]; /* the first PEs all to one port */
    }
    for (int op = 0; op < 6; op++) {
        uint64_t cyc, want_rounds, want_conf;
        uint32_t bad = 0;
        int kind = 0;
        mp2_netstats st = {0};
        memset(addr, 0, P * 4);
        /* the first pattern, remembered */
        memcpy(r.dest, p1, P * 4);
        assert_int_equal(rtr_send(r.n, r.out, r.dest, r.val, r.act, &cyc, &bad, &st), 0);
        /* the mix up to CUT, then a fault at CUT */
        memcpy(r.dest, mix, P * 4);
        const int memfault = op >= 4;
        if (memfault)
            addr[CUT] = r.m.pmem_bytes - 2; /* a word across the end of memory */
        else
            r.dest[CUT] = P;
        int rc;
        const int what = op < 4 ? op : op - 2; /* send, fetch, load, store */
        switch (what) {
        case 0: rc = rtr_send(r.n, r.out, r.dest, r.val, r.act, &cyc, &bad, &st); break;
        case 1: rc = rtr_fetch(r.n, r.out, r.dest, r.val, r.act, &cyc, &bad, &st); break;
        case 2:
            rc = rtr_load(r.n, &pe, 4, r.out, r.dest, addr, 0, r.act, &cyc, &bad, &kind, &st);
            break;
        default:
            rc = rtr_store(r.n, &pe, 4, r.dest, addr, 0, r.val, r.act, &cyc, &bad, &kind, &st);
            break;
        }
        assert_int_equal(rc, -1);
        assert_int_equal(bad, CUT);
        if (what >= 2)
            assert_int_equal(kind, memfault ? 2 : 1);
        /* the mix itself: CUT's target back to the first pattern's */
        addr[CUT] = 0;
        r.dest[CUT] = p1[CUT];
        reference_rounds(&r.m, r.dest, r.act, &want_rounds, &want_conf);
        memset(&st, 0, sizeof st);
        if (op % 2)
            rc = rtr_store(r.n, &pe, 4, r.dest, addr, 0, r.val, r.act, &cyc, &bad, &kind, &st);
        else
            rc = rtr_fetch(r.n, r.out, r.dest, r.val, r.act, &cyc, &bad, &st);
        assert_int_equal(rc, 0);
        assert_int_equal(st.router_rounds, want_rounds);
        assert_int_equal(st.router_conflicts, want_conf);
        assert_true(want_rounds >= CUT); /* far from the first pattern's */
    }
    free(p1);
    free(mix);
    free(addr);
    pe_free(&pe);
    rig_free(&r);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_identity_16_rounds),
        cmocka_unit_test(test_load_bits),
        cmocka_unit_test(test_random_permutation_16k),
        cmocka_unit_test(test_all_to_one),
        cmocka_unit_test(test_known_port_conflict),
        cmocka_unit_test(test_collision_winner),
        cmocka_unit_test(test_fetch_and_faults),
        cmocka_unit_test(test_arbitration_matches_reference),
        cmocka_unit_test(test_arbitration_rounds_words),
        cmocka_unit_test(test_repeated_patterns),
        cmocka_unit_test(test_pattern_cache),
        cmocka_unit_test(test_all_to_one_1m),
        cmocka_unit_test(test_store_overlap),
        cmocka_unit_test(test_store_groups),
        cmocka_unit_test(test_arbitration_cluster_shapes),
        cmocka_unit_test(test_store_matches_reference),
        cmocka_unit_test(test_store_threads),
        cmocka_unit_test(test_load_threads),
        cmocka_unit_test(test_aliased_columns),
        cmocka_unit_test(test_fault_forgets_pattern),
    };
    return cmocka_run_group_tests_name("router", tests, NULL, NULL);
}
