/* test_event.c — the event heap: shuffled timestamps come out sorted, equal timestamps come
 * out in push order, pushes interleaved with pops, and the clock never runs backwards. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include "mp2/event.h"
#include "testutil.h"

static void test_shuffled(void **state)
{
    (void)state;
    enum { N = 5000 };
    uint32_t perm[N], seed = 12345;
    for (uint32_t i = 0; i < N; i++)
        perm[i] = i;
    for (uint32_t i = N - 1; i > 0; i--) {
        uint32_t j = test_rand(&seed) % (i + 1), t = perm[i];
        perm[i] = perm[j];
        perm[j] = t;
    }
    mp2_evq q;
    ev_init(&q);
    for (uint32_t i = 0; i < N; i++)
        ev_push(&q, perm[i] * 3u, 7, perm[i]);
    assert_int_equal(ev_size(&q), N);
    mp2_event e;
    for (uint32_t i = 0; i < N; i++) {
        assert_int_equal(ev_pop(&q, &e), 0);
        assert_int_equal(e.time, i * 3u);
        assert_int_equal(e.arg, i);
        assert_int_equal(e.kind, 7);
        assert_int_equal(q.now, i * 3u);
    }
    assert_int_equal(ev_pop(&q, &e), -1);
    assert_null(ev_peek(&q));
    ev_free(&q);
}

/* Ties: many events on few timestamps, pushed in a scrambled time order; within a timestamp
 * they must come out in push order (their arg records it). */
static void test_ties(void **state)
{
    (void)state;
    mp2_evq q;
    ev_init(&q);
    uint32_t seed = 99, count[4] = {0};
    uint32_t order[4][1000];
    for (uint32_t i = 0; i < 2000; i++) {
        uint32_t t = test_rand(&seed) % 4;
        order[t][count[t]++] = i;
        ev_push(&q, t, 0, i);
    }
    mp2_event e;
    for (uint32_t t = 0; t < 4; t++)
        for (uint32_t k = 0; k < count[t]; k++) {
            assert_int_equal(ev_pop(&q, &e), 0);
            assert_int_equal(e.time, t);
            assert_int_equal(e.arg, order[t][k]);
        }
    assert_int_equal(ev_size(&q), 0);
    ev_free(&q);
}

/* A simulation-like pattern: pop one, push a few later ones (some at the same time). */
static void test_interleaved(void **state)
{
    (void)state;
    mp2_evq q;
    ev_init(&q);
    ev_push(&q, 0, 0, 0);
    uint64_t last_t = 0, last_seq = 0, popped = 0;
    uint32_t seed = 7;
    mp2_event e;
    while (ev_pop(&q, &e) == 0) {
        assert_true(e.time > last_t || (e.time == last_t && (popped == 0 || e.seq > last_seq)));
        last_t = e.time;
        last_seq = e.seq;
        popped++;
        if (q.pushed < 20000) {
            unsigned k = test_rand(&seed) % 3;
            for (unsigned j = 0; j < k + 1; j++)
                ev_push(&q, e.time + test_rand(&seed) % 3, 1, 0);
        }
    }
    assert_int_equal(popped, q.pushed);
    ev_free(&q);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_shuffled),
        cmocka_unit_test(test_ties),
        cmocka_unit_test(test_interleaved),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
