/*
 * Host checks of the bearing kernel's integer building blocks against libm (double):
 * CORDIC sin/cos, atan2 over the full circle, the atan table, coefficient scaling, the
 * no-neighbour rule and the rotating window's centre. Prints one line per failed check and
 * "ok N checks" at the end; exits 1 on any failure (tests/test_firmware_bearing.py runs it).
 */
#include <math.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif
#include <stdio.h>
#include <stdlib.h>

#include "bearing.h"

static int failures, checks;

static void check(int ok, const char *what, double got, double limit)
{
    checks++;
    if (!ok) {
        failures++;
        printf("FAIL %s: %.9g (limit %.9g)\n", what, got, limit);
    }
}

static double wrap_deg(double a)
{
    while (a >= 180.0) {
        a -= 360.0;
    }
    while (a < -180.0) {
        a += 360.0;
    }
    return a;
}

static void cordic_matches_libm(void)
{
    double worst = 0;
    for (uint32_t i = 0; i < 4096; i++) {
        uint32_t bam = i * 1048573u; /* odd step: visits every octant */
        int32_t c, s;
        bearing_cordic(bam, &c, &s);
        double a = bam / 4294967296.0 * 2 * M_PI;
        double e = fmax(fabs(c / 1073741824.0 - cos(a)), fabs(s / 1073741824.0 - sin(a)));
        worst = fmax(worst, e);
    }
    check(worst < 2e-6, "cordic max abs error", worst, 2e-6);
}

static void atan2_matches_libm(void)
{
    double worst = 0;
    srand(7);
    for (int i = 0; i < 200000; i++) {
        int32_t x = (int32_t)((rand() % 2000001) - 1000000) * ((i % 3) ? 1 : 613);
        int32_t y = (int32_t)((rand() % 2000001) - 1000000) * ((i % 5) ? 1 : 397);
        if (x == 0 && y == 0) {
            continue;
        }
        double got = bearing_atan2(y, x) * 360.0 / 65536.0;
        double e = fabs(wrap_deg(got - atan2(y, x) * 180.0 / M_PI));
        worst = fmax(worst, e);
    }
    check(worst < 0.008, "atan2 max error deg", worst, 0.008);
    check(bearing_atan2(0, 5) == 0, "atan2(0, +x) is 0", bearing_atan2(0, 5), 0);
    check(bearing_atan2(5, 0) == 16384, "atan2(+y, 0) is +90 deg", bearing_atan2(5, 0), 16384);
    check(bearing_atan2(-5, 0) == -16384, "atan2(-y, 0) is -90", bearing_atan2(-5, 0), -16384);
    check(bearing_atan2(7, 7) == 8192, "atan2(1, 1) is 45 deg", bearing_atan2(7, 7), 8192);
}

static void front_window_with_default_weights(void)
{
    bearing_weights_t w;
    bearing_model_t m;
    bearing_result_t r;
    bearing_weights_default(&w);
    bearing_model_load(&m, &w);
    uint16_t only_ir3[8] = {0, 0, 900, 0, 0, 0, 0, 0};
    bearing_compute(&m, only_ir3, 0, &r);
    check(r.status == MONA_BEARING_STATUS_OK && r.angle == 16384, "IR3 alone reads +90 deg",
          r.angle, 16384);
    uint16_t ir1_ir2[8] = {500, 500, 0, 0, 0, 0, 0, 0};
    bearing_compute(&m, ir1_ir2, 0, &r);
    check(r.angle == 4096, "IR1 = IR2 reads +22.5 deg", r.angle, 4096);
    check(r.signal == 1000 && r.active == 2, "signal and active count", r.signal, 1000);
    uint16_t faint[8] = {7, 7, 7, 7, 7, 7, 7, 7};
    bearing_compute(&m, faint, 0x81, &r);
    check(r.status == MONA_BEARING_STATUS_NO_NEIGHBOUR && r.angle == 0 && r.active == 0,
          "all below threshold is no neighbour", r.status, MONA_BEARING_STATUS_NO_NEIGHBOUR);
    check(r.saturated == 0x81, "saturation mask passes through", r.saturated, 0x81);
}

static void rotating_window_centres_on_the_strongest_direction(void)
{
    bearing_weights_t w;
    bearing_model_t m;
    bearing_result_t r;
    bearing_weights_default(&w);
    w.window = MONA_WINDOW_ROTATING;
    bearing_model_load(&m, &w);
    for (uint8_t c = 0; c < 8; c++) {
        uint16_t s[8] = {0};
        s[c] = 800;
        s[(c + 1) & 7] = 300;
        s[(c - 1) & 7] = 200;
        bearing_compute(&m, s, 0, &r);
        double expect =
            atan2(300 * sin(M_PI / 4) - 200 * sin(M_PI / 4), 800 + 500 * cos(M_PI / 4)) * 180.0 /
                M_PI +
            45.0 * c;
        double e = fabs(wrap_deg(r.angle * 360.0 / 65536.0 - expect));
        check(r.centre == c, "rotating window centre", r.centre, c);
        check(e < 0.01, "rotating bearing error deg", e, 0.01);
    }
}

static void coefficients_use_fifteen_bits(void)
{
    bearing_weights_t w;
    bearing_model_t m;
    bearing_weights_default(&w);
    for (uint8_t i = 0; i < 8; i++) {
        w.eta[i] = 200; /* tiny gains: the common scaling keeps the precision */
    }
    bearing_model_load(&m, &w);
    int largest = 0;
    for (uint8_t c = 0; c < 8; c++) {
        for (uint8_t j = 0; j < BEARING_ROW; j++) {
            largest = abs(m.row[c][j]) > largest ? abs(m.row[c][j]) : largest;
        }
    }
    check(largest >= 16384 && largest <= 32767, "largest coefficient in [2^14, 2^15)", largest,
          32767);
}

int main(void)
{
    cordic_matches_libm();
    atan2_matches_libm();
    front_window_with_default_weights();
    rotating_window_centres_on_the_strongest_direction();
    coefficients_use_fifteen_bits();
    printf("%s %d checks\n", failures ? "FAILED" : "ok", checks);
    return failures ? 1 : 0;
}
