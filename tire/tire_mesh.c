/* tire_mesh.c: mesh wheels: loading through assimp, welding, topology checks, angular bins. */
#include <assimp/cimport.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "tire_internal.h"

tvMeshOptions tv_mesh_options_default(void) {
  tvMeshOptions o;
  o.scale = 1.0;
  o.axle_axis = 1;
  o.mode = TV_MESH_ENVELOPE;
  o.keep_origin = 0;
  return o;
}

typedef struct WeldKey {
  double p[3];
  uint32_t idx;
} WeldKey;

static int cmp_vertex(const void* a, const void* b) {
  const WeldKey* p = a;
  const WeldKey* q = b;
  for (int k = 0; k < 3; k++) {
    if (p->p[k] < q->p[k]) return -1;
    if (p->p[k] > q->p[k]) return 1;
  }
  return (p->idx > q->idx) - (p->idx < q->idx);
}

/* merge vertices with identical coordinates in place; remap[] gives each old vertex its new
 * index; returns the new count, 0 when memory is short */
static uint32_t weld(double* v, uint32_t nv, uint32_t* remap) {
  WeldKey* key = malloc(sizeof(WeldKey) * (nv ? nv : 1));
  if (!key) return 0;
  for (uint32_t k = 0; k < nv; k++) {
    memcpy(key[k].p, v + 3 * (size_t)k, sizeof key[k].p);
    key[k].idx = k;
  }
  qsort(key, nv, sizeof *key, cmp_vertex);
  uint32_t n = 0;
  for (uint32_t k = 0; k < nv; k++) {
    if (n == 0 || memcmp(key[k].p, v + 3 * (size_t)(n - 1), sizeof key[k].p) != 0) {
      memcpy(v + 3 * (size_t)n, key[k].p, sizeof key[k].p);
      n++;
    }
    remap[key[k].idx] = n - 1;
  }
  free(key);
  return n;
}

/* an edge of triangle t (its k-th, from vertex k to k + 1): the edges sorted by their ends
 * give each edge's uses (topology) and each triangle's neighbours (faces) */
typedef struct Edge {
  uint32_t a, b; /* a < b */
  uint32_t t;
  uint8_t k;
  int8_t dir; /* +1 when the triangle runs a -> b */
} Edge;

static int cmp_edge(const void* x, const void* y) {
  const Edge* p = x;
  const Edge* q = y;
  if (p->a != q->a) return p->a < q->a ? -1 : 1;
  if (p->b != q->b) return p->b < q->b ? -1 : 1;
  return (p->t > q->t) - (p->t < q->t);
}

/* the 3 nt edges of the triangles, sorted; NULL when memory is short */
static Edge* sorted_edges(const uint32_t* tris, uint32_t nt) {
  size_t ne = 3 * (size_t)nt;
  Edge* e = malloc(sizeof(Edge) * (ne ? ne : 1));
  if (!e) return NULL;
  for (uint32_t t = 0; t < nt; t++)
    for (int k = 0; k < 3; k++) {
      uint32_t a = tris[3 * t + k], b = tris[3 * t + (k + 1) % 3];
      Edge* x = &e[3 * (size_t)t + k];
      x->a = a < b ? a : b;
      x->b = a < b ? b : a;
      x->t = t;
      x->k = (uint8_t)k;
      x->dir = a < b ? 1 : -1;
    }
  qsort(e, ne, sizeof *e, cmp_edge);
  return e;
}

/* open, non-manifold and misoriented edge counts */
static int topology(const uint32_t* tris, uint32_t nt, tvMeshInfo* info) {
  size_t ne = 3 * (size_t)nt;
  Edge* e = sorted_edges(tris, nt);
  if (!e) return TV_ERR_NOMEM;
  info->open_edges = info->nonmanifold_edges = info->misoriented_edges = 0;
  for (size_t i = 0; i < ne;) {
    size_t j = i;
    int sum = 0;
    while (j < ne && e[j].a == e[i].a && e[j].b == e[i].b) sum += e[j++].dir;
    size_t uses = j - i;
    if (uses == 1)
      info->open_edges++;
    else if (uses > 2)
      info->nonmanifold_edges++;
    else if (sum != 0)
      info->misoriented_edges++;
    i = j;
  }
  free(e);
  return TV_OK;
}

static double signed_volume(const double* v, const uint32_t* tris, uint32_t nt) {
  double vol = 0.0;
  for (uint32_t t = 0; t < nt; t++) {
    const double* a = v + 3 * (size_t)tris[3 * t];
    const double* b = v + 3 * (size_t)tris[3 * t + 1];
    const double* c = v + 3 * (size_t)tris[3 * t + 2];
    vol += (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) +
            a[2] * (b[0] * c[1] - b[1] * c[0])) /
           6.0;
  }
  return vol;
}

static double wrap_angle(double a) {
  while (a >= TV_PI) a -= 2 * TV_PI;
  while (a < -TV_PI) a += 2 * TV_PI;
  return a;
}

/* whether the polygon through vertices q[0..3] (in order around it) is flat and strictly
 * convex */
static int flat_convex_quad(const double* v, const uint32_t* q) {
  const double* p[4] = {v + 3 * (size_t)q[0], v + 3 * (size_t)q[1], v + 3 * (size_t)q[2],
                        v + 3 * (size_t)q[3]};
  double n[3] = {0, 0, 0}, len = 0;
  // the polygon's normal (Newell's sums) and its size
  for (int i = 0; i < 4; i++) {
    const double *a = p[i], *b = p[(i + 1) % 4];
    n[0] += (a[1] - b[1]) * (a[2] + b[2]);
    n[1] += (a[2] - b[2]) * (a[0] + b[0]);
    n[2] += (a[0] - b[0]) * (a[1] + b[1]);
    double d = fabs(b[0] - a[0]) + fabs(b[1] - a[1]) + fabs(b[2] - a[2]);
    if (d > len) len = d;
  }
  double nn = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
  if (!(nn > 0)) return 0;
  for (int i = 0; i < 4; i++) {
    const double *a = p[i], *b = p[(i + 1) % 4], *c = p[(i + 2) % 4];
    // every vertex on the plane through the first, to the rounding of the coordinates
    double off = (n[0] * (a[0] - p[0][0]) + n[1] * (a[1] - p[0][1]) + n[2] * (a[2] - p[0][2])) / nn;
    if (fabs(off) > 1e-12 * len) return 0;
    // every turn the same way as the normal
    double e1[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
    double e2[3] = {c[0] - b[0], c[1] - b[1], c[2] - b[2]};
    double x[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
                   e1[0] * e2[1] - e1[1] * e2[0]};
    if (!(x[0] * n[0] + x[1] * n[1] + x[2] * n[2] > 0)) return 0;
  }
  return 1;
}

/* an edge along the axle (y): the same x and z at both ends */
static int along_axle(const double* p, const double* q) {
  return p[0] == q[0] && p[2] == q[2] && p[1] != q[1];
}

/* each face's prism code (tvMeshView): whether it is a parallelogram with two opposite edges
 * along the axle over one span, which the slicer otherwise tests for every face of every query */
static int build_prisms(tvWheel* w) {
  w->face_prism = calloc(w->nfaces ? w->nfaces : 1, 1);
  if (!w->face_prism) return TV_ERR_NOMEM;
  for (uint32_t k = 0; k < w->nfaces; k++) {
    const uint32_t* fv = w->faces + 4 * (size_t)k;
    if (fv[3] == TV_MESH_NO_VERTEX) continue;
    for (int e = 0; e < 2; e++) {
      const double *pa0 = w->verts + 3 * (size_t)fv[e], *pa1 = w->verts + 3 * (size_t)fv[e + 1];
      const double *pb0 = w->verts + 3 * (size_t)fv[e + 2];
      const double* pb1 = w->verts + 3 * (size_t)fv[(e + 3) & 3];
      if (along_axle(pa0, pa1) && along_axle(pb0, pb1) && pa1[1] == pb0[1] && pb1[1] == pa0[1]) {
        w->face_prism[k] = (uint8_t)(1 + e);
        break;
      }
    }
  }
  return TV_OK;
}

/* Faces for slicing: two triangles that share an edge (running opposite ways along it) and
 * form a flat convex quad are one face, so that a plane cuts one segment where it cut two (an
 * extruded tread is all such quads). A face lists its vertices around it in the triangles'
 * winding; a lone triangle has TV_MESH_NO_VERTEX as its fourth. Pairs are taken greedily in
 * triangle order: the same mesh gives the same faces. */
static int build_faces(tvWheel* w) {
  uint32_t nt = w->info.ntris;
  size_t ne = 3 * (size_t)nt;
  Edge* e = sorted_edges(w->tris, nt);
  uint32_t* nb = malloc(sizeof(uint32_t) * (ne ? ne : 1));
  uint8_t* used = calloc(nt ? nt : 1, 1);
  w->faces = malloc(4 * sizeof(uint32_t) * (nt ? nt : 1));
  if (!e || !nb || !used || !w->faces) {
    free(e);
    free(nb);
    free(used);
    return TV_ERR_NOMEM;
  }
  for (size_t i = 0; i < ne; i++) nb[i] = UINT32_MAX;
  // the neighbour across an edge that exactly two triangles share, in opposite directions
  for (size_t i = 0; i + 1 < ne; i++) {
    const Edge *x = &e[i], *y = &e[i + 1];
    if (x->a != y->a || x->b != y->b) continue;
    if (i + 2 < ne && e[i + 2].a == x->a && e[i + 2].b == x->b) continue;
    if (i > 0 && e[i - 1].a == x->a && e[i - 1].b == x->b) continue;
    if (x->dir == y->dir) continue;
    nb[3 * (size_t)x->t + x->k] = y->t;
    nb[3 * (size_t)y->t + y->k] = x->t;
  }
  uint32_t nf = 0;
  for (uint32_t t = 0; t < nt; t++) {
    if (used[t]) continue;
    const uint32_t* v = w->tris + 3 * (size_t)t;
    uint32_t* f = w->faces + 4 * (size_t)nf++;
    f[0] = v[0], f[1] = v[1], f[2] = v[2], f[3] = TV_MESH_NO_VERTEX;
    used[t] = 1;
    for (int k = 0; k < 3; k++) {
      uint32_t u = nb[3 * (size_t)t + k];
      if (u == UINT32_MAX || used[u]) continue;
      // u runs v[k+1] -> v[k] -> o: the quad is v[k], o, v[k+1], v[k+2]
      const uint32_t* uv = w->tris + 3 * (size_t)u;
      uint32_t o = uv[0] + uv[1] + uv[2] - v[k] - v[(k + 1) % 3];
      uint32_t q[4] = {v[k], o, v[(k + 1) % 3], v[(k + 2) % 3]};
      if (!flat_convex_quad(w->verts, q)) continue;
      memcpy(f, q, sizeof q);
      used[u] = 1;
      break;
    }
  }
  w->nfaces = nf;
  free(e);
  free(nb);
  free(used);
  return build_prisms(w);
}

/* group the slicing faces by the angle of their centroid about the axle (y) */
static int build_bins(tvWheel* w) {
  uint32_t nv = w->info.nverts, nt = w->nfaces;
  w->vert_phi = malloc(sizeof(double) * (nv ? nv : 1));
  w->vert_rho = malloc(sizeof(double) * (nv ? nv : 1));
  if (!w->vert_phi || !w->vert_rho) return TV_ERR_NOMEM;
  for (uint32_t k = 0; k < nv; k++) {
    const double* p = w->verts + 3 * (size_t)k;
    w->vert_phi[k] = atan2(p[0], -p[2]);
    w->vert_rho[k] = sqrt(p[0] * p[0] + p[2] * p[2]);
  }
  w->nbins = 256;
  uint32_t* bin_of = malloc(sizeof(uint32_t) * (nt ? nt : 1));
  w->bin_start = calloc(w->nbins + 1, sizeof(uint32_t));
  w->bin_tris = malloc(sizeof(uint32_t) * (nt ? nt : 1));
  w->wide_tris = malloc(sizeof(uint32_t) * (nt ? nt : 1));
  if (!bin_of || !w->bin_start || !w->bin_tris || !w->wide_tris) {
    free(bin_of);
    return TV_ERR_NOMEM;
  }
  const double wide_limit = TV_PI / 8;
  double halfspan = 0.0;
  w->nwide = 0;
  for (uint32_t t = 0; t < nt; t++) {
    const uint32_t* f = w->faces + 4 * (size_t)t;
    int fv = f[3] == TV_MESH_NO_VERTEX ? 3 : 4;
    double cx = 0, cz = 0;
    for (int k = 0; k < fv; k++) {
      cx += w->verts[3 * (size_t)f[k]];
      cz += w->verts[3 * (size_t)f[k] + 2];
    }
    double phic = atan2(cx, -cz), span = 0.0;
    int near_axle = 0;
    for (int k = 0; k < fv; k++) {
      double d = fabs(wrap_angle(w->vert_phi[f[k]] - phic));
      // a vertex on the axle has no angle: it lies within any sector the triangle touches
      if (w->vert_rho[f[k]] < 1e-9 * (w->radius > 0 ? w->radius : 1.0)) continue;
      if (d > span) span = d;
    }
    if (cx * cx + cz * cz < 1e-18) near_axle = 1;
    if (span > wide_limit || near_axle) {
      w->wide_tris[w->nwide++] = t;
      bin_of[t] = UINT32_MAX;
      continue;
    }
    if (span > halfspan) halfspan = span;
    uint32_t b = (uint32_t)floor((phic + TV_PI) / (2 * TV_PI) * w->nbins);
    if (b >= w->nbins) b = w->nbins - 1;
    bin_of[t] = b;
    w->bin_start[b + 1]++;
  }
  for (uint32_t b = 0; b < w->nbins; b++) w->bin_start[b + 1] += w->bin_start[b];
  uint32_t* fill = calloc(w->nbins, sizeof(uint32_t));
  if (!fill) {
    free(bin_of);
    return TV_ERR_NOMEM;
  }
  for (uint32_t t = 0; t < nt; t++)
    if (bin_of[t] != UINT32_MAX) w->bin_tris[w->bin_start[bin_of[t]] + fill[bin_of[t]]++] = t;
  free(fill);
  free(bin_of);
  w->bin_halfspan = halfspan;
  return TV_OK;
}

tvWheel* tv_wheel_create_mesh(const char* name, const double* verts_in, uint32_t nverts,
                              const uint32_t* tris_in, uint32_t ntris, const tvMeshOptions* opt_in,
                              tvError* err) {
  tvMeshOptions opt = opt_in ? *opt_in : tv_mesh_options_default();
  if (!(opt.scale > 0.0) || !isfinite(opt.scale)) {
    tv_error_set(err, TV_ERR_INVALID, "%s: scale=%g, expected a positive finite factor", name,
                 opt.scale);
    return NULL;
  }
  if (opt.axle_axis < 0 || opt.axle_axis > 2) {
    tv_error_set(err, TV_ERR_INVALID, "%s: axle axis %d, expected x, y or z", name, opt.axle_axis);
    return NULL;
  }
  if (opt.mode != TV_MESH_ENVELOPE && opt.mode != TV_MESH_SOLID) {
    tv_error_set(err, TV_ERR_INVALID, "%s: mesh mode %d, expected solid or envelope", name,
                 (int)opt.mode);
    return NULL;
  }
  if (ntris == 0 || nverts < 3) {
    tv_error_set(err, TV_ERR_FORMAT,
                 "%s: %u triangles and %u vertices, expected a mesh with "
                 "at least one triangle",
                 name, ntris, nverts);
    return NULL;
  }
  for (uint32_t k = 0; k < 3 * nverts; k++)
    if (!isfinite(verts_in[k])) {
      tv_error_set(err, TV_ERR_FORMAT, "%s: vertex %u has a non-finite coordinate %g", name, k / 3,
                   verts_in[k]);
      return NULL;
    }
  for (uint32_t k = 0; k < 3 * ntris; k++)
    if (tris_in[k] >= nverts) {
      tv_error_set(err, TV_ERR_FORMAT, "%s: triangle %u uses vertex %u, only %u exist", name, k / 3,
                   tris_in[k], nverts);
      return NULL;
    }
  tvWheel* w = calloc(1, sizeof *w);
  double* v = malloc(3 * sizeof(double) * nverts);
  uint32_t* remap = malloc(sizeof(uint32_t) * nverts);
  uint32_t* tris = malloc(3 * sizeof(uint32_t) * ntris);
  if (!w || !v || !remap || !tris) goto nomem;
  w->kind = TV_WHEEL_MESH;
  snprintf(w->name, sizeof w->name, "%s", name);

  // scale and turn the axle onto y: a cyclic permutation keeps the handedness
  for (uint32_t k = 0; k < nverts; k++) {
    const double* p = verts_in + 3 * (size_t)k;
    double* q = v + 3 * (size_t)k;
    int a = opt.axle_axis; /* file axis that becomes y */
    q[1] = p[a] * opt.scale;
    q[2] = p[(a + 1) % 3] * opt.scale;
    q[0] = p[(a + 2) % 3] * opt.scale;
  }
  if (!opt.keep_origin) {
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (uint32_t k = 0; k < nverts; k++)
      for (int c = 0; c < 3; c++) {
        double x = v[3 * (size_t)k + c];
        if (x < lo[c]) lo[c] = x;
        if (x > hi[c]) hi[c] = x;
      }
    for (uint32_t k = 0; k < nverts; k++)
      for (int c = 0; c < 3; c++) v[3 * (size_t)k + c] -= 0.5 * (lo[c] + hi[c]);
  }
  uint32_t nv = weld(v, nverts, remap);
  if (nv == 0) goto nomem;
  // drop triangles that collapse after welding or have no area
  uint32_t nt = 0, degenerate = 0;
  for (uint32_t t = 0; t < ntris; t++) {
    uint32_t a = remap[tris_in[3 * t]], b = remap[tris_in[3 * t + 1]],
             c = remap[tris_in[3 * t + 2]];
    const double* pa = v + 3 * (size_t)a;
    const double* pb = v + 3 * (size_t)b;
    const double* pc = v + 3 * (size_t)c;
    double e1[3] = {pb[0] - pa[0], pb[1] - pa[1], pb[2] - pa[2]};
    double e2[3] = {pc[0] - pa[0], pc[1] - pa[1], pc[2] - pa[2]};
    double n0 = e1[1] * e2[2] - e1[2] * e2[1], n1 = e1[2] * e2[0] - e1[0] * e2[2],
           n2 = e1[0] * e2[1] - e1[1] * e2[0];
    if (a == b || b == c || a == c || n0 * n0 + n1 * n1 + n2 * n2 == 0.0) {
      degenerate++;
      continue;
    }
    tris[3 * nt] = a;
    tris[3 * nt + 1] = b;
    tris[3 * nt + 2] = c;
    nt++;
  }
  free(remap);
  remap = NULL;
  if (nt == 0) {
    tv_error_set(err, TV_ERR_FORMAT,
                 "%s: all %u triangles are degenerate, expected a mesh with area", name, ntris);
    goto fail;
  }
  w->verts = v;
  w->tris = tris;
  v = NULL;
  tris = NULL;
  w->info.nverts = nv;
  w->info.ntris = nt;
  w->info.degenerate_tris = degenerate;
  w->info.mode = opt.mode;
  if (topology(w->tris, nt, &w->info) != TV_OK) goto nomem;
  w->info.volume = signed_volume(w->verts, w->tris, nt);
  if (opt.mode == TV_MESH_SOLID) {
    if (w->info.open_edges || w->info.nonmanifold_edges || w->info.misoriented_edges) {
      tv_error_set(err, TV_ERR_INVALID,
                   "%s: mode=solid needs a watertight manifold mesh, found %u open, %u "
                   "non-manifold and %u misoriented edges; use mode=envelope",
                   name, w->info.open_edges, w->info.nonmanifold_edges, w->info.misoriented_edges);
      goto fail;
    }
    // make the winding outward: a positive enclosed volume
    if (w->info.volume < 0.0) {
      for (uint32_t t = 0; t < nt; t++) {
        uint32_t s = w->tris[3 * t + 1];
        w->tris[3 * t + 1] = w->tris[3 * t + 2];
        w->tris[3 * t + 2] = s;
      }
      w->info.volume = -w->info.volume;
    }
  }
  double rmax = 0.0, ylo = INFINITY, yhi = -INFINITY;
  for (uint32_t k = 0; k < nv; k++) {
    const double* p = w->verts + 3 * (size_t)k;
    double r = sqrt(p[0] * p[0] + p[2] * p[2]);
    if (r > rmax) rmax = r;
    if (p[1] < ylo) ylo = p[1];
    if (p[1] > yhi) yhi = p[1];
  }
  w->radius = rmax;
  w->width = yhi - ylo;
  w->halfw = fabs(ylo) > fabs(yhi) ? fabs(ylo) : fabs(yhi);
  if (build_faces(w) != TV_OK || build_bins(w) != TV_OK) goto nomem;
  w->bvh = tv_embree_build(w->verts, nv, w->tris, nt, name, err);
  if (!w->bvh) goto fail;
  return w;
nomem:
  tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory for %u vertices and %u triangles", name,
               nverts, ntris);
fail:
  free(v);
  free(remap);
  free(tris);
  tv_wheel_destroy(w);
  return NULL;
}

static const char* base_name(const char* path) {
  const char* s = strrchr(path, '/');
  return s ? s + 1 : path;
}

tvWheel* tv_wheel_load_mesh(const char* path, const tvMeshOptions* opt, tvError* err) {
  struct stat st;
  if (stat(path, &st) != 0) {
    tv_error_set(err, TV_ERR_IO, "%s: cannot open: no such file", path);
    return NULL;
  }
  if (!S_ISREG(st.st_mode) || st.st_size == 0) {
    tv_error_set(err, TV_ERR_FORMAT, "%s: %s, expected a mesh file", path,
                 S_ISREG(st.st_mode) ? "empty file" : "not a regular file");
    return NULL;
  }
  const struct aiScene* sc =
      aiImportFile(path, aiProcess_Triangulate | aiProcess_PreTransformVertices |
                             aiProcess_SortByPType | aiProcess_ValidateDataStructure);
  if (!sc) {
    tv_error_set(err, TV_ERR_FORMAT, "%s: assimp cannot read it: %s", path, aiGetErrorString());
    return NULL;
  }
  // gather every triangle of every mesh into one list
  size_t nv = 0, nt = 0;
  for (unsigned m = 0; m < sc->mNumMeshes; m++) {
    const struct aiMesh* me = sc->mMeshes[m];
    nv += me->mNumVertices;
    for (unsigned f = 0; f < me->mNumFaces; f++) nt += me->mFaces[f].mNumIndices == 3;
  }
  if (nt == 0) {
    tv_error_set(err, TV_ERR_FORMAT, "%s: no triangles in %u meshes, expected a surface mesh", path,
                 sc->mNumMeshes);
    aiReleaseImport(sc);
    return NULL;
  }
  if (nv > UINT32_MAX / 4 || nt > UINT32_MAX / 4) {
    tv_error_set(err, TV_ERR_FORMAT, "%s: %zu vertices, more than supported", path, nv);
    aiReleaseImport(sc);
    return NULL;
  }
  double* v = malloc(3 * sizeof(double) * nv);
  uint32_t* t = malloc(3 * sizeof(uint32_t) * nt);
  if (!v || !t) {
    free(v);
    free(t);
    aiReleaseImport(sc);
    tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory", path);
    return NULL;
  }
  size_t vo = 0, to = 0;
  for (unsigned m = 0; m < sc->mNumMeshes; m++) {
    const struct aiMesh* me = sc->mMeshes[m];
    for (unsigned k = 0; k < me->mNumVertices; k++) {
      v[3 * (vo + k)] = me->mVertices[k].x;
      v[3 * (vo + k) + 1] = me->mVertices[k].y;
      v[3 * (vo + k) + 2] = me->mVertices[k].z;
    }
    for (unsigned f = 0; f < me->mNumFaces; f++) {
      const struct aiFace* fa = &me->mFaces[f];
      if (fa->mNumIndices != 3) continue;
      for (int k = 0; k < 3; k++) t[3 * to + k] = (uint32_t)(vo + fa->mIndices[k]);
      to++;
    }
    vo += me->mNumVertices;
  }
  aiReleaseImport(sc);
  tvWheel* w = tv_wheel_create_mesh(base_name(path), v, (uint32_t)nv, t, (uint32_t)nt, opt, err);
  free(v);
  free(t);
  return w;
}

int tv_wheel_mesh_info(const tvWheel* w, tvMeshInfo* info) {
  if (!w || w->kind != TV_WHEEL_MESH) return TV_ERR_INVALID;
  *info = w->info;
  return TV_OK;
}

int tv_wheel_mesh_view(const tvWheel* w, tvMeshView* view) {
  if (!w || w->kind != TV_WHEEL_MESH) return TV_ERR_INVALID;
  view->nverts = w->info.nverts;
  view->ntris = w->info.ntris;
  view->verts = w->verts;
  view->tris = w->tris;
  view->vert_phi = w->vert_phi;
  view->vert_rho = w->vert_rho;
  view->nbins = w->nbins;
  view->bin_start = w->bin_start;
  view->nfaces = w->nfaces;
  view->faces = w->faces;
  view->face_prism = w->face_prism;
  view->bin_faces = w->bin_tris;
  view->bin_halfspan = w->bin_halfspan;
  view->nwide = w->nwide;
  view->wide_faces = w->wide_tris;
  view->mode = w->info.mode;
  return TV_OK;
}
