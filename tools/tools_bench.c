/* tools_bench.c: `terravol bench`: contact-engine throughput on fixed, documented workloads.
 *
 * Every workload presses a wheel 2 cm into seeded rough ground (RMS 5 mm, longest wavelength
 * 0.5 m, 5 octaves, 4 m x 4 m) at 64 places spread over it, each with its own yaw jitter and
 * spin, so no two queries see the same columns. Depth is measured from the ground under the
 * wheel centre to the wheel's lowest point. With T threads, T streams of queries run at once,
 * each with its own scratch; figures are the median of repeated timed runs:
 *   queries_per_s  queries finished per second of wall time
 *   columns_per_s  footprint columns examined per second
 *   us_per_query   wall time per query (1e6 / queries_per_s)
 *   us_per_query_min  the fastest of the timed runs (the least disturbed on a shared machine)
 *   speedup_vs_first  the first thread count's time over this one's, run against run: the
 *                     counts take turns, one timed run each a round, and this is the median
 *                     over the rounds (a pair of runs sees about the same load on a shared
 *                     machine; the ratio of two medians taken minutes apart need not)
 *   host_busy_cores  the cores other work kept busy in the tenth of a second before the
 *                    workload began (from /proc/stat, less this process's own): beside such
 *                    work the figures read slow, the two-thread ones most (a warning on stderr
 *                    above 0.3)
 * The batch workload is one rover step: six grousered wheels at 5 mm in one tv_contact_batch
 * call, spread over the T threads; its "query" is the whole step.
 * The step workloads time a wheel's whole step on dry sand: the contact query with its columns,
 * the hypervolume wrench and the commit of the soil's deformation (each thread stream on its own
 * copy of the terrain); the six-wheel step does the six queries and wrenches over the T threads
 * as the simulation does (the queries costliest first, by the columns each visited last step,
 * then the wrenches, each after its query) and commits the wheels whose footprints are apart in
 * parallel too, begun ahead (tv_commit_batch_begin_ahead: a wheel's commit may start once it and
 * the wheels that read where it writes are evaluated). Each thread times its work on wheels, so
 * the six-wheel step also gives
 *   thread_busy   the share of the T threads' time spent on wheels (the rest: waiting for a
 *                 wheel's query, evaluation or an earlier commit, the end of the parallel part,
 *                 the serial glue around it)
 *   us_per_wheel  a wheel's query, wrench and commit as the thread that made them timed them
 * and the speedup over one thread is about T x (the busy shares' ratio) x (the per-wheel times'
 * ratio): how well the work is shared, and how much slower each thread runs beside the other.
 * Their wheels roll, as in a traverse: 64 wheels, each on a lane of its own (8 lanes 0.45 m
 * apart, 8 starts 0.45 m apart on each), at 0.1 m/s with slip 0.2, 20 ms a step (2 mm), their
 * lowest points 2 cm below the undisturbed ground. A lap is LAP_STEPS steps from the starts on
 * fresh soil; its first WARM_STEPS steps are made untimed (until the wheel has rolled 0.1 m its
 * rut behind it is still growing), then every step is timed; then the soil is put back as it was
 * and the next lap starts. So the figure is a rolling wheel's step in its steady state: soil
 * loaded ahead, its own rut unloading behind; it does not drift with the number of passes. (A
 * wheel stepped again and again where it stands costs 1.3 to 1.4 times as much, and more the
 * longer it stands: every column grazes the surface it left.) */
#include <math.h>
#include <omp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tools_cmds.h"
#include "tools_spec.h"

#define NPOSES 64
/* a rolling step: its time, the steps of a lap (0.25 m: the next start's rut lies 0.45 m ahead,
 * less the two half contacts) and of those the first, untimed */
#define ROLL_DT 0.02
#define LAP_STEPS 125
#define WARM_STEPS 50

typedef struct Workload {
  const char* name;
  const char* wheel; /* spec; "@" is replaced by the meshes folder */
  double cell;
  double camber, yaw; /* rad */
  int batch;          /* 1: six wheels per query through tv_contact_batch */
  int step;           /* 1: query, wrench and soil commit per wheel */
} Workload;

static const Workload workloads[] = {
    {"torus_upright_1cm", "torus:outer=0.25,tube=0.1", 0.01, 0, 0, 0, 0},
    {"torus_upright_5mm", "torus:outer=0.25,tube=0.1", 0.005, 0, 0, 0, 0},
    {"cylinder_1cm", "cylinder:radius=0.25,width=0.4", 0.01, 0, 0, 0, 0},
    {"cylinder_5mm", "cylinder:radius=0.25,width=0.4", 0.005, 0, 0, 0, 0},
    {"torus_camber10_yaw30_1cm", "torus:outer=0.25,tube=0.1", 0.01, 10 * TV_PI / 180,
     30 * TV_PI / 180, 0, 0},
    {"grouser_mesh_envelope_1cm", "mesh:file=@/grouser_wheel.obj,mode=envelope", 0.01, 0, 0, 0, 0},
    {"grouser_mesh_solid_1cm", "mesh:file=@/grouser_wheel.obj,mode=solid", 0.01, 0, 0, 0, 0},
    {"grouser_mesh_envelope_5mm", "mesh:file=@/grouser_wheel.obj,mode=envelope", 0.005, 0, 0, 0, 0},
    {"rover_6_wheels_5mm_batch", "mesh:file=@/grouser_wheel.obj,mode=envelope", 0.005, 0, 0, 1, 0},
    {"step_grouser_1cm", "mesh:file=@/grouser_wheel.obj,mode=envelope", 0.01, 0, 0, 0, 1},
    {"step_grouser_5mm", "mesh:file=@/grouser_wheel.obj,mode=envelope", 0.005, 0, 0, 0, 1},
    {"step_rover_6_wheels_5mm", "mesh:file=@/grouser_wheel.obj,mode=envelope", 0.005, 0, 0, 1, 1},
};

static void usage(FILE* f) {
  fprintf(f,
          "usage: terravol bench [--threads N[,M...]] [--repeat R] [--seconds S] [--only NAME]\n"
          "                      [--meshes DIR] [--json]\n"
          "  default threads 1,2; each figure is the median of R (default 5) timed runs of about\n"
          "  S (default 0.2) seconds each, the thread counts taking turns run by run; speedup is\n"
          "  the median over those rounds of the first count's time over this one's\n");
}

/* the height of a wheel's lowest point below its centre in pose p (its spin aside) */
static double lowest_below_centre(const tvWheel* w, const tvPose* p) {
  double m[9];
  tv_quat_to_mat(p->quat, m);
  return tv_wheel_reach_below(w, m[7]);
}

/* poses 2 cm deep at 64 places on the terrain */
static void make_poses(const tvTerrain* t, const tvWheel* w, const Workload* wl, tvPose* poses) {
  tvRng rng;
  tv_rng_seed(&rng, 20261213);
  for (int k = 0; k < NPOSES; k++) {
    double x = -1.4 + 2.8 * tv_rng_uniform(&rng), y = -1.4 + 2.8 * tv_rng_uniform(&rng);
    double yaw = wl->yaw + 0.2 * (tv_rng_uniform(&rng) - 0.5);
    double spin = 2 * TV_PI * tv_rng_uniform(&rng);
    double ground = tv_terrain_height_at(t, x, y);
    tvPose p = tv_pose_from_euler(x, y, 0.0, wl->camber, spin, yaw);
    p.pos[2] = ground + lowest_below_centre(w, &p) - 0.02;
    poses[k] = p;
  }
}

/* where a rolling wheel starts (its yaw and spin there) and how far below the undisturbed
 * ground its centre stays above its lowest point's 2 cm */
typedef struct Track {
  double x, y, yaw, spin, lift;
} Track;

/* the step workloads' 64 tracks: lane k / 8, start k % 8, each with its own yaw jitter and
 * spin */
static void make_tracks(const tvWheel* w, const Workload* wl, Track* tracks) {
  tvRng rng;
  tv_rng_seed(&rng, 20261214);
  for (int k = 0; k < NPOSES; k++) {
    Track* tr = &tracks[k];
    tr->x = -1.575 + 0.45 * (k % 8);
    tr->y = -1.575 + 0.45 * (k / 8);
    tr->yaw = wl->yaw + 0.2 * (tv_rng_uniform(&rng) - 0.5);
    tr->spin = 2 * TV_PI * tv_rng_uniform(&rng);
    tvPose p = tv_pose_from_euler(0, 0, 0, wl->camber, tr->spin, tr->yaw);
    tr->lift = lowest_below_centre(w, &p) - 0.02;
  }
}

typedef struct Result {
  double qps, cps, us;
  double us_min; /* the fastest timed run: the least disturbed on a shared machine */
  /* the six-wheel step's (else 0): the share of the threads' time spent on wheels, and a
   * wheel's query, wrench and commit as timed by the thread doing them (medians of the runs) */
  double busy, us_wheel;
} Result;

/* everything a pass of queries needs, per thread stream */
typedef struct Bench {
  const tvTerrain* t;
  tvTerrain* tt[16]; /* step workloads: a terrain of its own per stream */
  const tvWheel* w;
  const Workload* wl;
  const tvPose* poses;
  const Track* tracks;
  int32_t steps[NPOSES]; /* the steps each track's wheel has made on this lap */
  int64_t visited[NPOSES]; /* the columns its last step visited (0 before any) */
  int threads;
  tvContactScratch* sc[16];
  tvForceScratch* fs[16];
  tvSoilTable tab;
  int64_t columns; /* of the last pass */
  double busy;     /* seconds the threads spent on wheels (the six-wheel step), since cleared */
} Bench;

/* one wheel's contact and wrench; its columns stay in the scratch for the commit */
typedef struct WheelEval {
  tvVolumeMetrics m;
  tvWrench wr;
  const tvContactColumn* cols;
  size_t n;
} WheelEval;

/* the step workloads' motion: 0.1 m/s along x, the wheel (R = 0.25 m) turning for slip 0.2 */
static const tvWheelMotion bench_motion = {{0.1, 0, 0}, {0, 0.1 / 0.25 / 0.8, 0}};

/* track k's wheel where its steps on this lap have rolled it: on along x at the motion's speed,
 * turned by its spin, 2 cm deep below the undisturbed ground there */
static tvPose track_pose(const Bench* b, int k) {
  const Track* tr = &b->tracks[k];
  double s = (double)b->steps[k] * ROLL_DT;
  double x = tr->x + bench_motion.vel[0] * s;
  tvPose p = tv_pose_from_euler(x, tr->y, 0.0, b->wl->camber, tr->spin + bench_motion.omega[1] * s,
                                tr->yaw);
  p.pos[2] = tv_terrain_height_at(b->t, x, tr->y) + tr->lift;
  return p;
}

/* a wheel's contact query with its columns, then its wrench */
static int wheel_query(const tvTerrain* t, const tvWheel* w, const tvPose* p, tvContactScratch* sc,
                       WheelEval* e, tvError* err) {
  tvContactOptions o = tv_contact_options_default();
  o.want_columns = 1;
  // what the force laws read, as the rover simulation asks: no centroid, inertia or normal
  o.want_moments = 0;
  o.want_normal = 0;
  if (tv_contact_query(t, w, p, &o, sc, &e->m, err) != TV_OK) return -1;
  e->cols = tv_contact_columns(sc, &e->n);
  return 0;
}

static int wheel_wrench(const tvTerrain* t, const tvSoilTable* tab, const tvWheel* w,
                        const tvPose* p, tvForceScratch* fs, WheelEval* e, tvError* err) {
  tvForceParams fp = tv_force_params_default();
  return tv_wheel_wrench(t, tab, w, p, &bench_motion, &e->m, e->cols, e->n, &fp, fs, &e->wr, err) !=
         TV_OK;
}

static int wheel_eval(const tvTerrain* t, const tvSoilTable* tab, const tvWheel* w, const tvPose* p,
                      tvContactScratch* sc, tvForceScratch* fs, WheelEval* e, tvError* err) {
  return wheel_query(t, w, p, sc, e, err) || wheel_wrench(t, tab, w, p, fs, e, err);
}

static int wheel_commit(tvTerrain* t, const tvSoilTable* tab, const tvWheel* w, const tvPose* p,
                        tvForceScratch* fs, const WheelEval* e, tvError* err) {
  tvForceParams fp = tv_force_params_default();
  return tv_wheel_commit(t, tab, w, p, &bench_motion, &e->m, e->cols, e->n, &fp, ROLL_DT, 0, fs,
                         NULL, err) != TV_OK;
}

static int wheel_step(tvTerrain* t, const tvSoilTable* tab, const tvWheel* w, const tvPose* p,
                      tvContactScratch* sc, tvForceScratch* fs, int64_t* columns, tvError* err) {
  WheelEval e;
  if (wheel_eval(t, tab, w, p, sc, fs, &e, err) || wheel_commit(t, tab, w, p, fs, &e, err))
    return -1;
  *columns += e.m.columns_visited;
  return 0;
}

/* six wheels of a rover step: queries and wrenches in parallel, then the commits as in wheel
 * order (they write the terrain), those of wheels far apart at once */
static int rover_step(Bench* b, int k, tvError* err) {
  tvPose six[6];
  WheelEval e[6];
  int tk[6];
  for (int q = 0; q < 6; q++) {
    tk[q] = (k + 11 * q) % NPOSES;
    six[q] = track_pose(b, tk[q]);
  }
  // the costliest wheels first, as the simulation takes them (by the columns each visited last
  // step): the threads then end together
  int order[6];
  int64_t cost[6];
  for (int q = 0; q < 6; q++) cost[q] = b->visited[tk[q]];
  tv_order_by_cost(6, cost, order);
  // the commits begun ahead (tv_commit_batch_begin_ahead), in the order the wheels are
  // evaluated (commit i is wheel order[i]'s): a wheel's commit may start once it and the wheels
  // that read where it writes are evaluated
  const tvWheel* ws[6];
  tvPose cp[6];
  tvWheelMotion mo[6];
  tvVolumeMetrics m[6];
  const tvContactColumn* cols[6];
  size_t ncols[6];
  tvForceScratch* cf[6];
  int32_t reads[6 * 4];
  int ready[6] = {0}, at[6];
  tvTerrain* t = b->tt[0];
  for (int i = 0; i < 6; i++) {
    int q = order[i];
    at[q] = i;
    ws[i] = b->w;
    cp[i] = six[q];
    mo[i] = bench_motion;
    ncols[i] = 0;
    cf[i] = b->fs[q];
    tv_wheel_read_tiles(t, b->w, &six[q], reads + 4 * i);
  }
  tvForceParams fp = tv_force_params_default();
  tvCommitBatch cb;
  if (tv_commit_batch_begin_ahead(&cb, t, &b->tab, 6, ws, cp, mo, m, cols, ncols, &fp, ROLL_DT, 0,
                                  cf, ready, reads, err) != TV_OK)
    return -1;
  cb.tally = 0;
  // twelve tasks handed out in turn, the queries in that order, then their wrenches (a wrench
  // waits for its query: 1 done, 2 failed), the shorter tasks last; then each thread commits.
  // A wheel is ready for its commit once its wrench is done (a failed one commits nothing)
  int bad = 0, next = 0, queried[6] = {0};
  double busy = 0.0;
#pragma omp parallel num_threads(b->threads) reduction(+ : bad, busy)
  {
    for (;;) {
      int task;
#pragma omp atomic capture seq_cst
      task = next++;
      if (task >= 12) break;
      int q = order[task % 6];
      tvError ee;
      int got = task >= 6 ? tv_wait_flag(&queried[q]) : 0;
      double t0 = tv_now();
      if (task < 6) {
        int failed = wheel_query(t, b->w, &six[q], b->sc[q], &e[q], &ee);
        bad += failed;
#pragma omp atomic write seq_cst
        queried[q] = failed ? 2 : 1;
      } else {
        int failed = got != 1 || wheel_wrench(t, &b->tab, b->w, &six[q], b->fs[q], &e[q], &ee);
        bad += got == 1 && failed;
        int i = at[q];
        m[i] = e[q].m;
        cols[i] = e[q].cols;
        ncols[i] = failed ? 0 : e[q].n;
#pragma omp atomic write seq_cst
        ready[i] = 1;
      }
      busy += tv_now() - t0;
    }
    double t0 = tv_now();
    tv_commit_batch_work(&cb);
    busy += tv_now() - t0;
  }
  busy -= cb.waited;
  int crc = tv_commit_batch_end(&cb, NULL, err);
  if (bad) return tv_error_set(err, TV_ERR_NUMERIC, "bench: a rover step failed");
  if (crc != TV_OK) return -1;
  for (int q = 0; q < 6; q++) {
    b->columns += e[q].m.columns_visited;
    b->visited[tk[q]] = e[q].m.columns_visited;
  }
  b->busy += busy;
  tv_soil_step_end(t);
  for (int q = 0; q < 6; q++) b->steps[tk[q]]++;
  return 0;
}

static int one_pass(Bench* b, tvError* err) {
  const Workload* wl = b->wl;
  tvContactOptions o = tv_contact_options_default();
  b->columns = 0;
  if (wl->batch && wl->step) {
    for (int k = 0; k < NPOSES; k++)
      if (rover_step(b, k, err)) return -1;
    return 0;
  }
  if (wl->batch) {
    const tvWheel* wheels[6] = {b->w, b->w, b->w, b->w, b->w, b->w};
    tvVolumeMetrics m[6];
    for (int k = 0; k < NPOSES; k++) {
      tvPose six[6];
      for (int q = 0; q < 6; q++) six[q] = b->poses[(k + 11 * q) % NPOSES];
      if (tv_contact_batch(b->t, 6, wheels, six, &o, b->sc, b->threads, m, err) != TV_OK) return -1;
      for (int q = 0; q < 6; q++) b->columns += m[q].columns_visited;
    }
    return 0;
  }
  int64_t cols = 0;
  int bad = 0;
#pragma omp parallel for schedule(static) num_threads(b->threads) reduction(+ : cols, bad)
  for (int k = 0; k < NPOSES; k++) {
    int th = omp_get_thread_num();
    tvError e;
    if (wl->step) {
      int64_t c = 0;
      tvPose p = track_pose(b, k);
      if (wheel_step(b->tt[th], &b->tab, b->w, &p, b->sc[th], b->fs[th], &c, &e)) bad++;
      b->steps[k]++;
      cols += c;
    } else {
      tvVolumeMetrics mm;
      if (tv_contact_query(b->t, b->w, &b->poses[k], &o, b->sc[th], &mm, &e) != TV_OK) bad++;
      cols += mm.columns_visited;
    }
  }
  if (bad) return tv_error_set(err, TV_ERR_NUMERIC, "bench: %d queries failed", bad);
  b->columns = cols;
  return 0;
}

/* the step workloads' soil as it was, on every stream's copy: a lap's start */
static int fresh_soil(Bench* b, tvError* err) {
  for (int k = 0; k < (b->wl->batch ? 1 : b->threads); k++) {
    tv_terrain_destroy(b->tt[k]);
    b->tt[k] = tv_terrain_clone(b->t, err);
    if (!b->tt[k] || tv_soil_prepare(b->tt[k], err) != TV_OK) return -1;
  }
  memset(b->steps, 0, sizeof b->steps);
  return 0;
}

/* before a timed pass of a step workload: a new lap where this one has no pass left, and the
 * lap's untimed first steps (a pass steps every track once, the six-wheel step's six times) */
static int lap_ready(Bench* b, tvError* err) {
  int per_pass = b->wl->batch ? 6 : 1;
  if (b->steps[0] + per_pass > LAP_STEPS && fresh_soil(b, err)) return -1;
  while (b->steps[0] < WARM_STEPS)
    if (one_pass(b, err)) return -1;
  return 0;
}

/* a timed pass: its seconds added to *spent (out of line, so that a profiler can count the timed
 * passes alone: valgrind --tool=callgrind --toggle-collect=timed_pass) */
__attribute__((noinline, noclone)) static int timed_pass(Bench* b, double* spent, tvError* err) {
  double a = tv_now();
  int rc = one_pass(b, err);
  *spent += tv_now() - a;
  return rc;
}

/* one timed run of `passes` passes: microseconds per query (0 on failure); a step workload's
 * passes timed one by one, its laps' first steps and fresh soil between them untimed. The
 * six-wheel step's busy share and time per wheel in *busy and *us_wheel. */
static double bench_run(Bench* b, int passes, double* busy, double* us_wheel, tvError* err) {
  double spent = 0, wheel_s = 0;
  for (int p = 0; p < passes; p++) {
    if (b->wl->step && lap_ready(b, err)) return 0;
    b->busy = 0;
    if (timed_pass(b, &spent, err)) return 0;
    wheel_s += b->busy;
  }
  // (a pass of the six-wheel step is a step of each track: six wheels a step; other workloads
  // time no wheels)
  double wheels = b->wl->batch && b->wl->step ? 6.0 * NPOSES * passes : 0.0;
  *busy = spent > 0 ? wheel_s / (spent * b->threads) : 0;
  *us_wheel = wheels > 0 ? wheel_s * 1e6 / wheels : 0;
  return spent * 1e6 / ((double)passes * NPOSES);
}

/* a workload's state for one thread count: its scratch (and the step workloads' terrain
 * copies), warmed up, with the passes per timed run that make a run last about `seconds` */
static int bench_open(Bench* b, const tvTerrain* t, const tvWheel* w, const Workload* wl,
                      const tvPose* poses, const Track* tracks, int threads, double seconds,
                      int* passes, int64_t* cols_per_pass, tvError* err) {
  memset(b, 0, sizeof *b);
  b->t = t;
  b->w = w;
  b->wl = wl;
  b->poses = poses;
  b->tracks = tracks;
  b->threads = threads;
  b->tab.count = 1;
  int rc = tv_soil_named("dry_sand", &b->tab.soil[0], err) != TV_OK;
  for (int k = 0; k < 16; k++) {
    b->sc[k] = tv_contact_scratch_create();
    b->fs[k] = tv_force_scratch_create();
    if (!b->sc[k] || !b->fs[k]) rc = tv_error_set(err, TV_ERR_NOMEM, "bench: out of memory");
  }
  if (wl->step && !rc) rc = fresh_soil(b, err);
  // warm-up: grow every scratch; then passes per run so one timed run lasts about `seconds`
  if (!rc) rc = one_pass(b, err);
  *passes = 1;
  while (!rc) {
    double busy, us_wheel;
    double us = bench_run(b, *passes, &busy, &us_wheel, err);
    if (!(us > 0)) rc = -1;
    if (rc || us * 1e-6 * NPOSES * *passes >= seconds || *passes >= (1 << 20)) break;
    *passes *= 2;
  }
  *cols_per_pass = b->columns;
  return rc;
}

static void bench_close(Bench* b) {
  for (int k = 0; k < 16; k++) {
    tv_contact_scratch_destroy(b->sc[k]);
    tv_force_scratch_destroy(b->fs[k]);
    tv_terrain_destroy(b->tt[k]);
  }
}

/* A workload at every thread count, in rounds: each round times one run of each count in
 * turn, so that a run and the one it is compared with see the same load on a shared machine.
 * Per count: the median and the fastest run, and the median over the rounds of the first
 * count's time over this one's (the speedup, paired round by round). */
static int run_workload(const tvTerrain* t, const tvWheel* w, const Workload* wl,
                        const tvPose* poses, const Track* tracks, const int* threads, int nthreads,
                        int repeat, double seconds, Result* res, double* speedup, tvError* err) {
  Bench* b = calloc((size_t)nthreads, sizeof(Bench));
  int* passes = calloc((size_t)nthreads, sizeof(int));
  int64_t* cols = calloc((size_t)nthreads, sizeof(int64_t));
  double* us = calloc((size_t)nthreads * (size_t)repeat, sizeof(double));
  double* busy = calloc((size_t)nthreads * (size_t)repeat, sizeof(double));
  double* us_wheel = calloc((size_t)nthreads * (size_t)repeat, sizeof(double));
  double* ratio = calloc((size_t)repeat, sizeof(double));
  int rc = !b || !passes || !cols || !us || !busy || !us_wheel || !ratio
               ? tv_error_set(err, TV_ERR_NOMEM, "bench: out of memory")
               : 0;
  int opened = 0;
  for (; opened < nthreads && !rc; opened++)
    rc = bench_open(&b[opened], t, w, wl, poses, tracks, threads[opened], seconds, &passes[opened],
                    &cols[opened], err);
  for (int r = 0; r < repeat && !rc; r++)
    for (int q = 0; q < nthreads && !rc; q++) {
      size_t at = (size_t)q * repeat + r;
      us[at] = bench_run(&b[q], passes[q], &busy[at], &us_wheel[at], err);
      if (!(us[(size_t)q * repeat + r] > 0)) rc = -1;
    }
  for (int q = 0; q < nthreads && !rc; q++) {
    double* u = us + (size_t)q * repeat;
    for (int r = 0; r < repeat; r++) ratio[r] = us[r] / u[r];
    speedup[q] = tv_quantile(ratio, (size_t)repeat, 0.5);
    double fastest = u[0];
    for (int r = 1; r < repeat; r++) fastest = u[r] < fastest ? u[r] : fastest;
    res[q].us = tv_quantile(u, (size_t)repeat, 0.5);
    res[q].us_min = fastest;
    res[q].busy = tv_quantile(busy + (size_t)q * repeat, (size_t)repeat, 0.5);
    res[q].us_wheel = tv_quantile(us_wheel + (size_t)q * repeat, (size_t)repeat, 0.5);
    res[q].qps = 1e6 / res[q].us;
    res[q].cps = res[q].qps * (double)cols[q] / NPOSES;
  }
  for (int q = 0; q < opened; q++) bench_close(&b[q]);
  free(b);
  free(passes);
  free(cols);
  free(us);
  free(busy);
  free(us_wheel);
  free(ratio);
  return rc;
}

int tv_cmd_bench(int argc, char** argv) {
  int threads[8] = {1, 2}, nthreads = 2, as_json = 0;
  long repeat = 5;
  double seconds = 0.2;
  const char* only = NULL;
  const char* meshes = TV_MESH_DIR;
  tvError err;
  tv_error_clear(&err);
  for (int k = 1; k < argc; k++) {
    const char* a = argv[k];
    const char* v = k + 1 < argc ? argv[k + 1] : NULL;
    int rc = 0;
    if (strcmp(a, "--help") == 0) {
      usage(stdout);
      return 0;
    } else if (strcmp(a, "--json") == 0) {
      as_json = 1;
      continue;
    } else if (!v) {
      fprintf(stderr, "terravol bench: option '%s' needs a value (or is unknown)\n", a);
      return 2;
    } else if (strcmp(a, "--threads") == 0) {
      double tv[8];
      int n = tv_parse_list(v, "--threads", 0, tv, 1, 8, &err);
      if (n < 0) return tv_fail("bench", &err);
      for (int q = 0; q < n; q++) {
        if (tv[q] < 1 || tv[q] > 16 || tv[q] != floor(tv[q])) {
          tv_error_set(&err, TV_ERR_INVALID, "--threads: %g, expected whole numbers 1 to 16",
                       tv[q]);
          return tv_fail("bench", &err);
        }
        threads[q] = (int)tv[q];
      }
      nthreads = n;
    } else if (strcmp(a, "--repeat") == 0)
      rc = tv_parse_int(v, "--repeat", 1, 101, &repeat, &err);
    else if (strcmp(a, "--seconds") == 0) {
      rc = tv_parse_number(v, "--seconds", 0, &seconds, &err);
      if (!rc && !(seconds > 0 && seconds <= 60))
        rc = tv_error_set(&err, TV_ERR_INVALID, "--seconds: %g, expected 0 < S <= 60", seconds);
    } else if (strcmp(a, "--only") == 0)
      only = v;
    else if (strcmp(a, "--meshes") == 0)
      meshes = v;
    else {
      fprintf(stderr, "terravol bench: unknown option '%s'\n", a);
      usage(stderr);
      return 2;
    }
    if (rc) return tv_fail("bench", &err);
    k++;
  }
  json_t* list = json_array();
  if (!as_json)
    printf("%-28s %7s %12s %14s %12s %12s %9s\n", "workload", "threads", "queries/s", "columns/s",
           "us/query", "best us", "speedup");
  tvTerrain* terr[2] = {NULL, NULL}; /* 1 cm and 5 mm */
  int found = 0;
  for (size_t k = 0; k < sizeof workloads / sizeof workloads[0]; k++) {
    const Workload* wl = &workloads[k];
    if (only && !strstr(wl->name, only)) continue;
    found = 1;
    int ti = wl->cell < 0.0075;
    if (!terr[ti]) {
      char spec[256];
      snprintf(spec, sizeof spec,
               "rough:rms=0.005,wavelength=0.5,octaves=5,persistence=0.5,seed=7,size=4x4,cell=%g",
               wl->cell);
      terr[ti] = tv_spec_terrain(spec, 0, &err);
      if (!terr[ti]) return tv_fail("bench", &err);
    }
    char wspec[4096];
    const char* at = strchr(wl->wheel, '@');
    if (at)
      snprintf(wspec, sizeof wspec, "%.*s%s%s", (int)(at - wl->wheel), wl->wheel, meshes, at + 1);
    else
      snprintf(wspec, sizeof wspec, "%s", wl->wheel);
    tvWheel* w = tv_spec_wheel(wspec, &err);
    if (!w) return tv_fail("bench", &err);
    tvPose poses[NPOSES];
    Track tracks[NPOSES];
    make_poses(terr[ti], w, wl, poses);
    make_tracks(w, wl, tracks);
    // what else the machine is doing as the workload starts (figures read slow beside it)
    int cores;
    double other = tv_busy_cores(0.1, &cores);
    if (other > 0.3)
      fprintf(stderr, "terravol bench: %s: %.1f of %d cores busy with other work: slow figures\n",
              wl->name, other, cores);
    Result res[8];
    double speedup[8];
    if (run_workload(terr[ti], w, wl, poses, tracks, threads, nthreads, (int)repeat, seconds, res,
                     speedup, &err)) {
      tv_wheel_destroy(w);
      return tv_fail("bench", &err);
    }
    for (int q = 0; q < nthreads; q++) {
      const Result* r = &res[q];
      json_t* o = json_object();
      json_object_set_new(o, "name", json_string(wl->name));
      json_object_set_new(o, "threads", json_integer(threads[q]));
      json_object_set_new(o, "queries_per_s", json_real(r->qps));
      json_object_set_new(o, "columns_per_s", json_real(r->cps));
      json_object_set_new(o, "us_per_query", json_real(r->us));
      json_object_set_new(o, "us_per_query_min", json_real(r->us_min));
      json_object_set_new(o, "speedup_vs_first", json_real(speedup[q]));
      if (other >= 0) json_object_set_new(o, "host_busy_cores", json_real(other));
      if (r->us_wheel > 0) {
        json_object_set_new(o, "thread_busy", json_real(r->busy));
        json_object_set_new(o, "us_per_wheel", json_real(r->us_wheel));
      }
      json_array_append_new(list, o);
      if (!as_json) {
        printf("%-28s %7d %12.0f %14.4g %12.3f %12.3f %9.2f\n", wl->name, threads[q], r->qps,
               r->cps, r->us, r->us_min, speedup[q]);
        if (r->us_wheel > 0)
          printf("%-28s %7s   (threads busy %.1f %% of the time, a wheel's step %.1f us)\n", "",
                 "", 100.0 * r->busy, r->us_wheel);
      }
      fflush(stdout);
    }
    tv_wheel_destroy(w);
  }
  tv_terrain_destroy(terr[0]);
  tv_terrain_destroy(terr[1]);
  if (!found) {
    fprintf(stderr, "terravol bench: no workload matches '%s'\n", only);
    json_decref(list);
    return 2;
  }
  if (as_json) {
    json_t* o = json_object();
    json_object_set_new(o, "workloads", list);
    json_object_set_new(o, "repeat", json_integer(repeat));
    tv_json_print(o);
    json_decref(o);
  } else {
    json_decref(list);
  }
  return 0;
}
