// MuJoCo's own per-stage timers (mjData.timer) on a model, as µs per env step: the MuJoCo half of
// benches/physics_stages.py. An env step is 2 mj_step calls (2 x 1/120 s) under 44 uniform random
// controls in [-1, 1], the keyframe "default" restored every 150 env steps, one thread; the same
// loop as the reference benchmark in ../shared/bench/mujoco.
//
//   cc -O2 -I$MJ/include benches/mujoco_stages.c $MJ/libmujoco.so.* -Wl,-rpath,$MJ -lm -o mj_stages
//   ./mj_stages MODEL.xml [env_steps=20000] [seed=1]
//
// Runs the loop twice: untimed (MuJoCo's own speed), then with mjcb_time set (MuJoCo times its
// stages only then; CLOCK_MONOTONIC in µs, scaled to CPU time by the loop's CPU/wall ratio).
// Prints one line per timer: `name µs_per_env_step calls_per_env_step`, then the env steps per
// CPU second of the timed and of the untimed loop.
#include <mujoco/mujoco.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

static uint64_t rng_state;

// splitmix64, mapped to [0, 1).
static double uniform01(void) {
  uint64_t z = (rng_state += 0x9E3779B97F4A7C15ULL);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  z ^= z >> 31;
  return (double)(z >> 11) / 9007199254740992.0;
}

static double cpu_s(void) {
  struct timespec t;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static mjtNum clock_us(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return 1e6 * (mjtNum)t.tv_sec + 1e-3 * (mjtNum)t.tv_nsec;
}

// Timer totals: a reset clears mjData.timer, so they are added up here before each reset.
static mjtNum total[mjNTIMER];
static long calls[mjNTIMER];

static void collect(mjData* d) {
  for (int i = 0; i < mjNTIMER; i++) {
    total[i] += d->timer[i].duration;
    calls[i] += d->timer[i].number;
    d->timer[i].duration = 0;
    d->timer[i].number = 0;
  }
}

static void run(const mjModel* m, mjData* d, int key, long env_steps) {
  for (long t = 0; t < env_steps; t++) {
    if (t % 150 == 0) {
      collect(d);
      if (key >= 0) mj_resetDataKeyframe(m, d, key); else mj_resetData(m, d);
    }
    for (int i = 0; i < m->nu; i++) d->ctrl[i] = 2.0 * uniform01() - 1.0;
    mj_step(m, d);
    mj_step(m, d);
  }
}

int main(int argc, char** argv) {
  if (argc < 2) {
    fprintf(stderr, "usage: %s MODEL.xml [env_steps] [seed]\n", argv[0]);
    return 2;
  }
  long env_steps = argc > 2 ? atol(argv[2]) : 20000;
  rng_state = argc > 3 ? (uint64_t)atoll(argv[3]) : 1;
  char err[1000];
  mjModel* m = mj_loadXML(argv[1], NULL, err, sizeof err);
  if (!m) {
    fprintf(stderr, "%s: %s\n", argv[1], err);
    return 2;
  }
  mjData* d = mj_makeData(m);
  int key = mj_name2id(m, mjOBJ_KEY, "default");
  run(m, d, key, 300);  // warm-up
  // Untimed first: MuJoCo's own speed, without the timers' clock reads.
  double c0 = cpu_s();
  run(m, d, key, env_steps);
  double untimed_cpu = cpu_s() - c0;
  mjcb_time = clock_us;
  collect(d);
  for (int i = 0; i < mjNTIMER; i++) total[i] = 0, calls[i] = 0;
  mjtNum t0 = clock_us();
  c0 = cpu_s();
  run(m, d, key, env_steps);
  double cpu = cpu_s() - c0;
  mjtNum wall = clock_us() - t0;
  collect(d);
  // The timers read wall time (a cheap clock); scaled by the loop's CPU/wall ratio they are CPU
  // time on a loaded machine too.
  double scale = cpu / (wall * 1e-6);
  static const char* names[mjNTIMER] = {
      "step", "forward", "inverse", "position", "velocity", "actuation", "constraint", "advance",
      "pos_kinematics", "pos_inertia", "pos_collision", "pos_make", "pos_project", "col_broad",
      "col_narrow"};
  for (int i = 0; i < mjNTIMER; i++) {
    printf("%s %.3f %.2f\n", names[i], scale * total[i] / env_steps, (double)calls[i] / env_steps);
  }
  printf("env_steps_per_cpu_s %.1f\n", env_steps / cpu);
  printf("untimed_env_steps_per_cpu_s %.1f\n", env_steps / untimed_cpu);
  mj_deleteData(d);
  mj_deleteModel(m);
  return 0;
}
