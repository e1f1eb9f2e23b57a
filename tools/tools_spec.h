/* tools_spec.h: the command line's shared pieces: option values, wheel and terrain specs. */
#ifndef TV_TOOLS_SPEC_H
#define TV_TOOLS_SPEC_H

#include <jansson.h>

#include "tv_engine.h"

/* A number from text: finite, with an optional "deg" suffix converted to radians when
 * angle is set. Returns 0, or -1 with err naming `what`. */
int tv_parse_number(const char* text, const char* what, int angle, double* out, tvError* err);

/* Comma-separated numbers; between min and max of them. Returns the count or -1. */
int tv_parse_list(const char* text, const char* what, int angle, double* out, int min, int max,
                  tvError* err);

/* A positive integer option. */
int tv_parse_int(const char* text, const char* what, long lo, long hi, long* out, tvError* err);

/* Wheel spec: cylinder:radius=R,width=B | torus:outer=R,tube=r |
 * mesh:file=PATH[,mode=envelope|solid][,scale=S][,axle=x|y|z]. */
tvWheel* tv_spec_wheel(const char* spec, tvError* err);

/* Terrain spec: flat:z=Z,size=WxH,cell=C | plane:z=Z,sx=..,sy=..,size=..,cell=.. |
 * rough:rms=..,wavelength=..,octaves=..,persistence=..,seed=..,z=..,size=..,cell=.. | a
 * terrain file (.tvt, memory-mapped; it keeps its own cell, so a different cell_override is
 * an error). cell_override > 0 replaces the spec's cell. The grid is centred on the
 * origin unless the spec gives origin=X,Y (its lower-left corner). */
tvTerrain* tv_spec_terrain(const char* spec, double cell_override, tvError* err);

/* A pose from x,y,z[,roll,pitch,yaw] (angles in radians, or with a deg suffix). */
int tv_spec_pose(const char* text, tvPose* pose, tvError* err);

/* JSON helpers: arrays of doubles, dumping one object on a line. */
json_t* tv_json_vec(const double* v, int n);
int tv_json_print(json_t* obj);

/* Sorts v (n values) in place and returns its q-quantile, the nearest rank (q 0.5 and n even:
 * the mean of the two middle values, the median); NaN for n 0. The benchmarks' figures. */
double tv_quantile(double* v, size_t n, double q);

/* CPU time from a /proc/stat text: of the cores in cpus (its "cpuN" lines), or of the whole
 * machine (cpus NULL: its "cpu" line), *busy the ticks spent on anything but idling and waiting
 * for I/O, *total all of them. Returns 0, or -1 when the file cannot be read or has no such
 * line. (cpu_set_t: <sched.h> with _GNU_SOURCE.) */
#ifdef CPU_SETSIZE
int tv_cpu_sample(const char* path, const cpu_set_t* cpus, unsigned long long* busy,
                  unsigned long long* total);
#endif

/* The cores busy with work other than this process's: the non-idle share of CPU time over
 * `window` seconds (this process sleeps through it) of the cores it may run on (its affinity:
 * a container's or taskset's; else every online core), times their count (*cores). Returns -1
 * where /proc/stat cannot be read. */
double tv_busy_cores(double window, int* cores);

/* The threads a subcommand runs on. asked > 0 (the user's --threads): that many, with a warning
 * on a terminal's stderr when other work keeps busy the cores they need (two lock-step threads
 * on two cores beside one busy core run some 3x slower than one thread). asked 0 (none given):
 * up to max, as many as the cores left free by other work, at least 1, with a note on a
 * terminal when that is fewer than max. The results are the same bits for any count. */
int tv_threads_for(const char* cmd, int max, long asked);

/* Report a failure of a subcommand on stderr: "terravol <cmd>: <message>". */
int tv_fail(const char* cmd, const tvError* err);

#endif
