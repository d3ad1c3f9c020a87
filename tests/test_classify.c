/* test_classify.c — the transfer function of DESIGN.md §6 and its parser. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>
#include <math.h>

#include "mp2/classify.h"
#include "mp2/util.h"

static void test_ramp(void **state)
{
    (void)state;
    cls_tf tf = cls_tf_default();
    static const struct { unsigned v; double a; } t[] = {
        { 0, 0 }, { 20, 0 }, { 60, 0.15 }, { 100, 0.3 }, { 255, 0.3 }, { 21, 0.3 / 80 } };
    for (size_t i = 0; i < sizeof t / sizeof t[0]; i++)
        assert_true(fabs(cls_alpha(&tf, t[i].v) - t[i].a) < 1e-6);
    assert_true(cls_color(255) == 1.0f && cls_color(0) == 0.0f);
    vol_t v;
    cls_vol c;
    assert_int_equal(vol_phantom("sphere", 16, &v), 0);
    cls_classify(&v, &tf, &c);
    for (size_t i = 0; i < 16 * 16 * 16; i++) {
        assert_true(c.alpha[i] == cls_alpha(&tf, v.v[i]));
        assert_true(c.color[i] == cls_color(v.v[i]));
    }
    cls_free(&c);
    tf.shade = 1;
    cls_classify(&v, &tf, &c);
    for (size_t i = 0; i < 16 * 16 * 16; i++)
        assert_true(c.color[i] <= cls_color(v.v[i]) + 1e-6f);
    cls_free(&c);
    vol_free(&v);
}

static void test_parse(void **state)
{
    (void)state;
    static char errs[256];
    mp2_capture_errors(errs, sizeof errs);
    cls_tf tf = cls_tf_default();
    assert_int_equal(cls_tf_parse("10,50,0.5", &tf), 0);
    assert_true(tf.t0 == 10 && tf.t1 == 50 && tf.amax == 0.5);
    static const char *bad[] = { "10,50", "50,10,0.5", "1,2,1.5", "a,b,c", "1,2,0.3,4" };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++)
        assert_int_equal(cls_tf_parse(bad[i], &tf), -1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_ramp),
        cmocka_unit_test(test_parse),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
