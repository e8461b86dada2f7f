/*
 * cycle.c: the Panda circle of examples/panda_circle.toml in C, with two exported
 * controls: its pseudoinverse (pinv.h) and the repeatable inverse designed by
 * examples/panda_design.toml (designed.h). Classical RK4, 1000 steps per cycle, over
 * the experiment's cycles; prints ||q(end of cycle k) - q0|| (rad) per cycle, as
 * `repik run` reports drift. The start, circle, speed and cycles come from
 * pinv_task.h (`repik export --task`), so they are the experiment's own.
 *
 * Build and run: make run   (see the Makefile)
 */
#include <math.h>
#include <stdio.h>

#include "designed.h"
#include "pinv.h"
#include "pinv_task.h"

#define N pinv_TASK_N
#define M pinv_TASK_M
#define STEPS 1000

/* Both controls are for the task's arm: a negative array size stops the build if not. */
typedef char same_arm[(pinv_N == N && designed_N == N && designed_M == M) ? 1 : -1];

typedef int (*velocity_fn)(const double *q, const double *xdot, double *qdot);

/* The task velocity at time t (s): the circle's tangent times the speed. */
static void task_velocity(double t, double xdot[M])
{
    static const double u[pinv_TASK_D] = pinv_TASK_U, v[pinv_TASK_D] = pinv_TASK_V;
    const double angle = pinv_TASK_SPEED * t / pinv_TASK_RADIUS;
    int i;
    for (i = 0; i < M; ++i) {
        xdot[i] = 0.0;
    }
    for (i = 0; i < pinv_TASK_D; ++i) {
        xdot[i] = pinv_TASK_SPEED * (-sin(angle) * u[i] + cos(angle) * v[i]);
    }
}

/* Drives `velocity` from q0 over the cycles; drift[k] after cycle k + 1. Returns how
   many calls returned 3 (outside a design's certified box, qdot still written), or -1
   at the first singularity (status 1 or 2: qdot is NaN). */
static long drive(velocity_fn velocity, const double q0[N], double drift[pinv_TASK_CYCLES])
{
    static const double c[4] = {0.0, 0.5, 0.5, 1.0};
    const double h = pinv_TASK_PERIOD / STEPS;
    double q[N], y[N], k[4][N], xdot[M];
    int cycle, step, stage, j;
    long outside = 0;
    for (j = 0; j < N; ++j) {
        q[j] = q0[j];
    }
    for (cycle = 0; cycle < pinv_TASK_CYCLES; ++cycle) {
        double sum = 0.0;
        for (step = 0; step < STEPS; ++step) {
            const long index = (long)cycle * STEPS + step;
            for (stage = 0; stage < 4; ++stage) {
                task_velocity(((double)index + c[stage]) * h, xdot);
                for (j = 0; j < N; ++j) {
                    y[j] = q[j] + (stage == 0 ? 0.0 : c[stage] * h * k[stage - 1][j]);
                }
                switch (velocity(y, xdot, k[stage])) {
                case 0:
                    break;
                case 3:
                    ++outside;
                    break;
                default:
                    return -1;
                }
            }
            for (j = 0; j < N; ++j) {
                q[j] += h / 6.0 * (k[0][j] + 2.0 * k[1][j] + 2.0 * k[2][j] + k[3][j]);
            }
        }
        for (j = 0; j < N; ++j) {
            sum += (q[j] - q0[j]) * (q[j] - q0[j]);
        }
        drift[cycle] = sqrt(sum);
    }
    return outside;
}

int main(void)
{
    static const double q0[N] = pinv_TASK_Q0;
    double pinv[pinv_TASK_CYCLES], designed[pinv_TASK_CYCLES];
    const long pinv_outside = drive(pinv_velocity, q0, pinv);
    const long designed_outside = drive(designed_velocity, q0, designed);
    int cycle;
    if (pinv_outside < 0 || designed_outside < 0) {
        fprintf(stderr, "cycle: a control met a singularity (%ld, %ld)\n", pinv_outside,
                designed_outside);
        return 1;
    }
    printf("Panda circle, RK4, %d steps per cycle: drift ||q - q0|| (rad)\n", STEPS);
    printf("cycle  pseudoinverse            designed\n");
    for (cycle = 0; cycle < pinv_TASK_CYCLES; ++cycle) {
        printf("%5d  %-23.17g  %.17g\n", cycle + 1, pinv[cycle], designed[cycle]);
    }
    printf("designed: %ld of %ld calls outside its certified box (status 3)\n",
           designed_outside, 4L * STEPS * pinv_TASK_CYCLES);
    return 0;
}
