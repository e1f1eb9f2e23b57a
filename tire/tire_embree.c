/* tire_embree.c: the Embree BVH of a mesh wheel and the ray casts the engine asks of it.
 * The only file that sees Embree types. */
#include <embree3/rtcore.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "tire_internal.h"

struct tvEmbree {
  RTCDevice device;
  RTCScene scene;
  float* normals; /* outward face normal per triangle, for entry/exit */
};

static void device_error(void* user, enum RTCError code, const char* str) {
  tvError* err = user;
  if (err && err->code == TV_OK) tv_error_set(err, TV_ERR_INVALID, "embree error %d: %s", (int)code, str);
}

tvEmbree* tv_embree_build(const double* verts, uint32_t nverts, const uint32_t* tris,
                          uint32_t ntris, const char* name, tvError* err) {
  tvEmbree* e = calloc(1, sizeof *e);
  if (!e) {
    tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory for the BVH", name);
    return NULL;
  }
  // a device of its own keeps every wheel independent: no global state
  e->device = rtcNewDevice("threads=1,verbose=0");
  if (!e->device) {
    tv_error_set(err, TV_ERR_UNSUPPORTED, "%s: cannot create an Embree device (error %d)", name,
                 (int)rtcGetDeviceError(NULL));
    free(e);
    return NULL;
  }
  tvError local;
  tv_error_clear(&local);
  rtcSetDeviceErrorFunction(e->device, device_error, &local);
  e->scene = rtcNewScene(e->device);
  rtcSetSceneFlags(e->scene, RTC_SCENE_FLAG_ROBUST | RTC_SCENE_FLAG_CONTEXT_FILTER_FUNCTION);
  rtcSetSceneBuildQuality(e->scene, RTC_BUILD_QUALITY_HIGH);
  RTCGeometry g = rtcNewGeometry(e->device, RTC_GEOMETRY_TYPE_TRIANGLE);
  float* vb = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                      3 * sizeof(float), nverts);
  unsigned* ib = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                         3 * sizeof(unsigned), ntris);
  e->normals = malloc(3 * sizeof(float) * (ntris ? ntris : 1));
  if (vb && ib && e->normals) {
    for (size_t k = 0; k < 3 * (size_t)nverts; k++) vb[k] = (float)verts[k];
    for (size_t k = 0; k < 3 * (size_t)ntris; k++) ib[k] = tris[k];
    for (uint32_t t = 0; t < ntris; t++) {
      const double* a = verts + 3 * (size_t)tris[3 * t];
      const double* b = verts + 3 * (size_t)tris[3 * t + 1];
      const double* c = verts + 3 * (size_t)tris[3 * t + 2];
      double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
      double v[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
      e->normals[3 * t] = (float)(u[1] * v[2] - u[2] * v[1]);
      e->normals[3 * t + 1] = (float)(u[2] * v[0] - u[0] * v[2]);
      e->normals[3 * t + 2] = (float)(u[0] * v[1] - u[1] * v[0]);
    }
    rtcCommitGeometry(g);
    rtcAttachGeometry(e->scene, g);
  }
  rtcReleaseGeometry(g);
  rtcCommitScene(e->scene);
  rtcSetDeviceErrorFunction(e->device, NULL, NULL);
  if (!vb || !ib || !e->normals || local.code != TV_OK) {
    tv_error_set(err, local.code != TV_OK ? local.code : TV_ERR_NOMEM, "%s: BVH build failed: %s",
                 name, local.code != TV_OK ? local.msg : "out of memory");
    tv_embree_release(e);
    return NULL;
  }
  return e;
}

void tv_embree_release(tvEmbree* e) {
  if (!e) return;
  if (e->scene) rtcReleaseScene(e->scene);
  if (e->device) rtcReleaseDevice(e->device);
  free(e->normals);
  free(e);
}

void tv_wheel_mesh_first_hits(const tvWheel* w, int n, const float* org, const float dir[3],
                              const float* tfar, float* t) {
  struct RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  struct RTCRayHit16 rh;
  _Alignas(64) int valid[16];
  if (n > 16) n = 16;
  for (int k = 0; k < 16; k++) {
    int on = k < n;
    valid[k] = on ? -1 : 0;
    rh.ray.org_x[k] = on ? org[3 * k] : 0.f;
    rh.ray.org_y[k] = on ? org[3 * k + 1] : 0.f;
    rh.ray.org_z[k] = on ? org[3 * k + 2] : 0.f;
    rh.ray.dir_x[k] = dir[0];
    rh.ray.dir_y[k] = dir[1];
    rh.ray.dir_z[k] = dir[2];
    rh.ray.tnear[k] = 0.f;
    rh.ray.tfar[k] = on ? tfar[k] : 0.f;
    rh.ray.time[k] = 0.f;
    rh.ray.mask[k] = 0xFFFFFFFFu;
    rh.ray.id[k] = (unsigned)k;
    rh.ray.flags[k] = 0;
    rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
  }
  rtcIntersect16(valid, w->bvh->scene, &ctx, &rh);
  for (int k = 0; k < n; k++)
    t[k] = rh.hit.geomID[k] == RTC_INVALID_GEOMETRY_ID ? INFINITY : rh.ray.tfar[k];
}

/* collect every hit along a ray: the filter records it and rejects it so traversal goes on */
typedef struct HitList {
  struct RTCIntersectContext ctx; /* first member: Embree hands this pointer back */
  const float* normals;
  float dir[3];
  float* t;
  uint8_t* enter;
  int n, max;
} HitList;

static void collect_hit(const struct RTCFilterFunctionNArguments* args) {
  HitList* h = (HitList*)args->context;
  for (unsigned k = 0; k < args->N; k++) {
    if (args->valid[k] != -1) continue;
    // the SoA layouts of RTCRayN and RTCHitN (rtcore_ray.h): tfar is field 8, primID field 5
    float tk = ((const float*)args->ray)[8 * args->N + k];
    unsigned prim = ((const unsigned*)args->hit)[5 * args->N + k];
    const float* nr = h->normals + 3 * (size_t)prim;
    float dn = nr[0] * h->dir[0] + nr[1] * h->dir[1] + nr[2] * h->dir[2];
    if (h->n < h->max) {
      h->t[h->n] = tk;
      h->enter[h->n] = dn < 0.f;
      h->n++;
    }
    args->valid[k] = 0;
  }
}

int tv_wheel_mesh_crossings(const tvWheel* w, const float org[3], const float dir[3], float tfar,
                            float* t, uint8_t* enter, int max) {
  HitList h;
  rtcInitIntersectContext(&h.ctx);
  h.ctx.filter = collect_hit;
  h.normals = w->bvh->normals;
  memcpy(h.dir, dir, sizeof h.dir);
  h.t = t;
  h.enter = enter;
  h.n = 0;
  h.max = max;
  struct RTCRayHit rh;
  rh.ray.org_x = org[0];
  rh.ray.org_y = org[1];
  rh.ray.org_z = org[2];
  rh.ray.dir_x = dir[0];
  rh.ray.dir_y = dir[1];
  rh.ray.dir_z = dir[2];
  rh.ray.tnear = 0.f;
  rh.ray.tfar = tfar;
  rh.ray.time = 0.f;
  rh.ray.mask = 0xFFFFFFFFu;
  rh.ray.id = 0;
  rh.ray.flags = 0;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(w->bvh->scene, &h.ctx, &rh);
  // sort by distance (few hits: insertion sort), then merge duplicates of shared edges
  int n = h.n;
  for (int i = 1; i < n; i++) {
    float ti = t[i];
    uint8_t ei = enter[i];
    int j = i - 1;
    while (j >= 0 && (t[j] > ti || (t[j] == ti && enter[j] > ei))) {
      t[j + 1] = t[j];
      enter[j + 1] = enter[j];
      j--;
    }
    t[j + 1] = ti;
    enter[j + 1] = ei;
  }
  int m = 0;
  for (int i = 0; i < n; i++) {
    if (m > 0 && enter[m - 1] == enter[i] && t[i] - t[m - 1] <= 1e-6f * (1.f + fabsf(t[i]))) continue;
    t[m] = t[i];
    enter[m] = enter[i];
    m++;
  }
  return m;
}
