/* ev_graph.c: drivetrains as linear graphs. Topology checks, normal tree, fundamental cutset
 * and circuit matrices (principle of orthogonality), elimination of the transducers' linear
 * relations, element laws, and the implicit DAE that IDA integrates. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "ev_internal.h"

#define NAME_LEN 64

typedef struct Edge {
  char name[NAME_LEN];
  tvEvElementType type;
  tvEvDomain domain;
  int from, to; /* nodes */
  int pair;     /* two-ports: the other port's edge, else -1 */
  int port_b;   /* 1 for port b of a two-port */
  double value, initial, coulomb, coulomb_speed, capacity_Ah, eta_c, eta_d;
  int ocv; /* index into the graph's splines, or -1 */
  int input;
  int law;  /* equation row, or -1 (transducer ports: their relations are eliminated) */
  int z;    /* internal state index, or -1 */
  int tree; /* 1: tree branch */
} Edge;

struct tvEvGraph {
  char name[NAME_LEN];
  Edge* e;
  int ne, ecap;
  char (*node)[NAME_LEN];
  int nn, ncap;
  tvEvSpline* spl;
  int nspl, scap;
  int committed;
  /* the assembled system */
  int ntree, nchord;
  int* tree_edges;  /* ntree */
  int* chord_edges; /* nchord */
  double* B;        /* nchord x ne: fundamental circuits, B x = 0 */
  double* Q;        /* ntree x ne: fundamental cutsets, Q y = 0 */
  int nxf, nyf, nz, nu, nlaw;
  double* Tx;   /* ne x nxf: x = Tx xf */
  double* Ty;   /* ne x nyf: y = Ty yf */
  int* xf_edge; /* the edge whose across is each free coordinate */
  int* yf_edge;
  int* z_edge;
  double* idv; /* nu: 1 differential, 0 algebraic */
  double* u0;
  double inputs[TV_EV_GRAPH_INPUTS];
  /* work arrays of the residual (no allocation there) */
  double *wx, *wxd, *wy, *wyd;
  /* the solver */
  tvEvDae* dae;
  double t;
  double *u, *up;
};

/* ------------------------------------------------------------------ building */

tvEvElement tv_ev_element(tvEvElementType type, const char* name, tvEvDomain domain,
                          const char* from, const char* to, double value) {
  tvEvElement e;
  memset(&e, 0, sizeof e);
  e.type = type;
  e.name = name;
  e.domain = domain;
  e.domain_b = domain;
  e.from = from;
  e.to = to;
  e.value = value;
  e.initial = NAN;
  e.coulomb_speed = 1.0;
  e.input = -1;
  return e;
}

tvEvGraph* tv_ev_graph_create(const char* name) {
  tvEvGraph* g = calloc(1, sizeof *g);
  if (g) snprintf(g->name, sizeof g->name, "%s", name ? name : "graph");
  return g;
}

static void free_assembly(tvEvGraph* g) {
  free(g->tree_edges);
  free(g->chord_edges);
  free(g->B);
  free(g->Q);
  free(g->Tx);
  free(g->Ty);
  free(g->xf_edge);
  free(g->yf_edge);
  free(g->z_edge);
  free(g->idv);
  free(g->u0);
  free(g->wx);
  free(g->wxd);
  free(g->wy);
  free(g->wyd);
  free(g->u);
  free(g->up);
}

void tv_ev_graph_destroy(tvEvGraph* g) {
  if (!g) return;
  tv_ev_dae_destroy(g->dae);
  free_assembly(g);
  free(g->e);
  free(g->node);
  free(g->spl);
  free(g);
}

static int node_index(tvEvGraph* g, const char* name, tvError* err) {
  for (int k = 0; k < g->nn; k++)
    if (strcmp(g->node[k], name) == 0) return k;
  if (strlen(name) >= NAME_LEN || !name[0])
    return tv_error_set(err, TV_ERR_INVALID, "%s: node name '%.80s' is empty or longer than %d",
                        g->name, name, NAME_LEN - 1);
  if (g->nn == g->ncap) {
    int cap = g->ncap ? 2 * g->ncap : 16;
    void* p = realloc(g->node, (size_t)cap * sizeof *g->node);
    if (!p) return tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory", g->name);
    g->node = p;
    g->ncap = cap;
  }
  snprintf(g->node[g->nn], NAME_LEN, "%s", name);
  return g->nn++;
}

static const char* type_name(tvEvElementType t) {
  switch (t) {
    case TV_EV_ACROSS_SOURCE:
      return "across source";
    case TV_EV_THROUGH_SOURCE:
      return "through source";
    case TV_EV_RESISTOR:
      return "resistor";
    case TV_EV_DAMPER:
      return "damper";
    case TV_EV_CAPACITOR:
      return "capacitor";
    case TV_EV_INDUCTOR:
      return "inductor";
    case TV_EV_OCV:
      return "OCV";
    case TV_EV_TRANSDUCER:
      return "transducer";
    case TV_EV_GYRATOR:
      return "gyrator";
  }
  return "?";
}

static int push_edge(tvEvGraph* g, const char* name, tvEvElementType type, tvEvDomain dom,
                     const char* from, const char* to, tvError* err) {
  if (!name || !name[0] || strlen(name) >= NAME_LEN)
    return tv_error_set(err, TV_ERR_INVALID, "%s: an edge needs a name of 1 to %d characters",
                        g->name, NAME_LEN - 1);
  for (int k = 0; k < g->ne; k++)
    if (strcmp(g->e[k].name, name) == 0)
      return tv_error_set(err, TV_ERR_INVALID, "%s: edge '%s' is defined twice", g->name, name);
  if (!from || !to)
    return tv_error_set(err, TV_ERR_INVALID, "%s: edge '%s' needs both nodes (from, to)", g->name,
                        name);
  if (strcmp(from, to) == 0)
    return tv_error_set(err, TV_ERR_INVALID, "%s: edge '%s' joins node '%s' to itself", g->name,
                        name, from);
  int a = node_index(g, from, err);
  if (a < 0) return a;
  int b = node_index(g, to, err);
  if (b < 0) return b;
  if (g->ne == g->ecap) {
    int cap = g->ecap ? 2 * g->ecap : 16;
    void* p = realloc(g->e, (size_t)cap * sizeof *g->e);
    if (!p) return tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory", g->name);
    g->e = p;
    g->ecap = cap;
  }
  Edge* e = &g->e[g->ne];
  memset(e, 0, sizeof *e);
  snprintf(e->name, sizeof e->name, "%s", name);
  e->type = type;
  e->domain = dom;
  e->from = a;
  e->to = b;
  e->pair = -1;
  e->ocv = -1;
  e->input = -1;
  e->law = -1;
  e->z = -1;
  e->initial = NAN;
  return g->ne++;
}

int tv_ev_graph_add(tvEvGraph* g, const tvEvElement* el, tvError* err) {
  if (g->committed)
    return tv_error_set(err, TV_ERR_INVALID, "%s: edge '%s' added after commit", g->name,
                        el->name ? el->name : "?");
  const char* nm = el->name ? el->name : "?";
  if (!isfinite(el->value))
    return tv_error_set(err, TV_ERR_INVALID, "%s: edge '%s': value %g, expected a finite number",
                        g->name, nm, el->value);
  switch (el->type) {
    case TV_EV_RESISTOR:
    case TV_EV_CAPACITOR:
    case TV_EV_INDUCTOR:
      if (!(el->value > 0))
        return tv_error_set(err, TV_ERR_INVALID, "%s: %s '%s': value %g, expected > 0", g->name,
                            type_name(el->type), nm, el->value);
      break;
    case TV_EV_DAMPER:
      if (!(el->value >= 0) || !(el->coulomb >= 0) || !(el->value > 0 || el->coulomb > 0) ||
          !(el->coulomb_speed > 0))
        return tv_error_set(err, TV_ERR_INVALID,
                            "%s: damper '%s': damping %g, Coulomb %g over %g, expected damping or "
                            "Coulomb friction > 0 and a speed > 0",
                            g->name, nm, el->value, el->coulomb, el->coulomb_speed);
      break;
    case TV_EV_TRANSDUCER:
    case TV_EV_GYRATOR:
      if (!(el->value != 0))
        return tv_error_set(err, TV_ERR_INVALID, "%s: %s '%s': ratio 0, expected non-zero", g->name,
                            type_name(el->type), nm);
      break;
    case TV_EV_OCV:
      if (!el->ocv || el->ocv->n < 2 || !(el->capacity_Ah > 0))
        return tv_error_set(err, TV_ERR_INVALID,
                            "%s: OCV '%s' needs a table and a capacity > 0 A h", g->name, nm);
      break;
    default:
      break;
  }
  if (el->input >= TV_EV_GRAPH_INPUTS)
    return tv_error_set(err, TV_ERR_INVALID, "%s: edge '%s': input %d, expected 0 to %d", g->name,
                        nm, el->input, TV_EV_GRAPH_INPUTS - 1);
  int two = el->type == TV_EV_TRANSDUCER || el->type == TV_EV_GYRATOR;
  char na[NAME_LEN + 2], nb[NAME_LEN + 2];
  if (two && !el->name_b) {
    snprintf(na, sizeof na, "%.60s.a", nm);
    snprintf(nb, sizeof nb, "%.60s.b", nm);
  } else {
    snprintf(na, sizeof na, "%.63s", nm);
    snprintf(nb, sizeof nb, "%.63s", el->name_b ? el->name_b : "");
  }
  int a = push_edge(g, na, el->type, el->domain, el->from, el->to, err);
  if (a < 0) return a;
  Edge* e = &g->e[a];
  e->value = el->value;
  e->initial = el->initial;
  e->coulomb = el->coulomb;
  e->coulomb_speed = el->coulomb_speed > 0 ? el->coulomb_speed : 1.0;
  e->input = el->input;
  if (el->type == TV_EV_OCV) {
    if (g->nspl == g->scap) {
      int cap = g->scap ? 2 * g->scap : 4;
      void* p = realloc(g->spl, (size_t)cap * sizeof *g->spl);
      if (!p) return tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory", g->name);
      g->spl = p;
      g->scap = cap;
    }
    g->spl[g->nspl] = *el->ocv;
    e = &g->e[a];
    e->ocv = g->nspl++;
    e->capacity_Ah = el->capacity_Ah;
    e->eta_c = el->efficiency_charge > 0 ? el->efficiency_charge : 1.0;
    e->eta_d = el->efficiency_discharge > 0 ? el->efficiency_discharge : 1.0;
  }
  if (two) {
    int b = push_edge(g, nb, el->type, el->domain_b, el->from_b, el->to_b, err);
    if (b < 0) {
      g->ne--; /* drop port a again: the element is added whole or not at all */
      return b;
    }
    g->e[a].pair = b;
    g->e[b].pair = a;
    g->e[b].port_b = 1;
    g->e[b].value = el->value;
  }
  return a;
}

int tv_ev_graph_add_motor(tvEvGraph* g, const char* name, const char* pos, const char* neg,
                          const char* shaft, const char* ref, const tvEvMotorParams* m,
                          tvError* err) {
  char where[NAME_LEN + 32];
  snprintf(where, sizeof where, "%s: dc_motor '%s'", g->name, name);
  if (tv_ev_motor_validate(m, where, err)) return TV_ERR_INVALID;
  // an ideal transducer conserves power, which needs one constant for emf and torque
  if (fabs(m->k_t - m->k_e) > 1e-12 * m->k_e)
    return tv_error_set(
        err, TV_ERR_INVALID,
        "%s.k_t_N_m_A: %g, expected k_e (%g): the graph's emf transducer conserves power", where,
        m->k_t, m->k_e);
  char n[8][NAME_LEN + 16];
  snprintf(n[0], sizeof n[0], "%.50s.R", name);
  snprintf(n[1], sizeof n[1], "%.50s.L", name);
  snprintf(n[2], sizeof n[2], "%.50s.emf", name);
  snprintf(n[3], sizeof n[3], "%.50s.shaft", name);
  snprintf(n[4], sizeof n[4], "%.50s.J", name);
  snprintf(n[5], sizeof n[5], "%.50s.b", name);
  snprintf(n[6], sizeof n[6], "%.50s.n1", name);
  snprintf(n[7], sizeof n[7], "%.50s.n2", name);
  int rc;
  const char* after_r = m->inductance_H > 0 ? n[6] : n[7];
  tvEvElement e =
      tv_ev_element(TV_EV_RESISTOR, n[0], TV_EV_ELECTRICAL, pos, after_r, m->resistance_ohm);
  if ((rc = tv_ev_graph_add(g, &e, err)) < 0) return rc;
  if (m->inductance_H > 0) {
    e = tv_ev_element(TV_EV_INDUCTOR, n[1], TV_EV_ELECTRICAL, n[6], n[7], m->inductance_H);
    if ((rc = tv_ev_graph_add(g, &e, err)) < 0) return rc;
  }
  e = tv_ev_element(TV_EV_TRANSDUCER, n[2], TV_EV_ELECTRICAL, n[7], neg, m->k_e);
  e.name_b = n[3];
  e.domain_b = TV_EV_ROTATIONAL;
  e.from_b = shaft;
  e.to_b = ref;
  if ((rc = tv_ev_graph_add(g, &e, err)) < 0) return rc;
  if (m->inertia_kg_m2 > 0) {
    e = tv_ev_element(TV_EV_CAPACITOR, n[4], TV_EV_ROTATIONAL, shaft, ref, m->inertia_kg_m2);
    if ((rc = tv_ev_graph_add(g, &e, err)) < 0) return rc;
  }
  if (m->viscous_N_m_s > 0 || m->coulomb_N_m > 0) {
    e = tv_ev_element(TV_EV_DAMPER, n[5], TV_EV_ROTATIONAL, shaft, ref, m->viscous_N_m_s);
    e.coulomb = m->coulomb_N_m;
    e.coulomb_speed = m->coulomb_speed_rad_s;
    if ((rc = tv_ev_graph_add(g, &e, err)) < 0) return rc;
  }
  return TV_OK;
}

int tv_ev_graph_add_battery(tvEvGraph* g, const char* name, const char* pos, const char* neg,
                            const tvEvBatteryParams* b, double soc0, tvError* err) {
  char where[NAME_LEN + 32];
  snprintf(where, sizeof where, "%s: battery '%s'", g->name, name);
  if (tv_ev_battery_validate(b, where, err)) return TV_ERR_INVALID;
  if (!(soc0 >= 0 && soc0 <= 1))
    return tv_error_set(err, TV_ERR_INVALID, "%s.initial_soc: %g, expected 0 to 1", where, soc0);
  // the pack: series cells add voltages and resistances, parallel ones divide them
  double ns = b->n_series, np = b->n_parallel;
  tvEvSpline ocv = b->ocv;
  for (int k = 0; k < ocv.n; k++) {
    ocv.y[k] *= ns;
    ocv.m[k] *= ns;
  }
  char n_ocv[NAME_LEN + 16], n_rc[3][NAME_LEN + 16], nm[NAME_LEN + 16];
  snprintf(n_ocv, sizeof n_ocv, "%.50s.n0", name);
  snprintf(n_rc[0], sizeof n_rc[0], "%.50s.n1", name);
  snprintf(n_rc[1], sizeof n_rc[1], "%.50s.n2", name);
  int rc;
  snprintf(nm, sizeof nm, "%.50s.ocv", name);
  tvEvElement e = tv_ev_element(TV_EV_OCV, nm, TV_EV_ELECTRICAL, n_ocv, neg, 0.0);
  e.ocv = &ocv;
  e.capacity_Ah = b->capacity_Ah * np;
  e.initial = soc0;
  e.efficiency_charge = b->efficiency_charge;
  e.efficiency_discharge = b->efficiency_discharge;
  if ((rc = tv_ev_graph_add(g, &e, err)) < 0) return rc;
  const char* prev = n_ocv;
  for (int k = 0; k < b->rc_pairs; k++) {
    snprintf(nm, sizeof nm, "%.50s.rp%d", name, k + 1);
    e = tv_ev_element(TV_EV_RESISTOR, nm, TV_EV_ELECTRICAL, prev, n_rc[k], b->rp_ohm[k] * ns / np);
    if ((rc = tv_ev_graph_add(g, &e, err)) < 0) return rc;
    snprintf(nm, sizeof nm, "%.50s.cp%d", name, k + 1);
    e = tv_ev_element(TV_EV_CAPACITOR, nm, TV_EV_ELECTRICAL, prev, n_rc[k], b->cp_F[k] * np / ns);
    e.initial = 0.0;
    if ((rc = tv_ev_graph_add(g, &e, err)) < 0) return rc;
    prev = n_rc[k];
  }
  snprintf(nm, sizeof nm, "%.50s.r0", name);
  if (b->r0_ohm > 0) {
    e = tv_ev_element(TV_EV_RESISTOR, nm, TV_EV_ELECTRICAL, prev, pos, b->r0_ohm * ns / np);
    if ((rc = tv_ev_graph_add(g, &e, err)) < 0) return rc;
  } else {
    return tv_error_set(err, TV_ERR_INVALID, "%s.r0_ohm: 0, expected > 0 in a graph", where);
  }
  return TV_OK;
}

/* ------------------------------------------------------------------ topology checks */

static int uf_find(int* p, int a) {
  while (p[a] != a) {
    p[a] = p[p[a]];
    a = p[a];
  }
  return a;
}

static int is_across_driver(const Edge* e) {
  return e->type == TV_EV_ACROSS_SOURCE || e->type == TV_EV_OCV;
}

static const char* across_source_word(tvEvDomain d) {
  return d == TV_EV_ELECTRICAL ? "voltage sources" : "speed sources";
}

static const char* through_source_word(tvEvDomain d) {
  return d == TV_EV_ELECTRICAL   ? "current sources"
         : d == TV_EV_ROTATIONAL ? "torque sources"
                                 : "force sources";
}

/* append ", name" to a message buffer */
static void add_name(char* buf, size_t n, const char* name) {
  size_t l = strlen(buf);
  if (l + strlen(name) + 3 < n) snprintf(buf + l, n - l, "%s%s", l ? ", " : "", name);
}

/* path between nodes a and b in the forest of edges marked in `use` (BFS); names into buf */
static void forest_path(const tvEvGraph* g, const char* use, int a, int b, char* buf, size_t n,
                        int* prev_edge, int* prev_node, int* queue) {
  for (int k = 0; k < g->nn; k++) prev_edge[k] = -2;
  int head = 0, tail = 0;
  queue[tail++] = a;
  prev_edge[a] = -1;
  while (head < tail) {
    int u = queue[head++];
    if (u == b) break;
    for (int k = 0; k < g->ne; k++) {
      if (!use[k]) continue;
      const Edge* e = &g->e[k];
      int w = e->from == u ? e->to : e->to == u ? e->from : -1;
      if (w >= 0 && prev_edge[w] == -2) {
        prev_edge[w] = k;
        prev_node[w] = u;
        queue[tail++] = w;
      }
    }
  }
  for (int u = b; u != a && prev_edge[u] >= 0; u = prev_node[u])
    add_name(buf, n, g->e[prev_edge[u]].name);
}

static int check_topology(tvEvGraph* g, tvError* err) {
  int nn = g->nn, ne = g->ne, rc = TV_OK;
  if (ne == 0) return tv_error_set(err, TV_ERR_INVALID, "%s: no edges", g->name);
  int* deg = calloc((size_t)nn, sizeof *deg);
  int* first = malloc((size_t)nn * sizeof *first);
  int* par = malloc((size_t)nn * sizeof *par);
  int* pe = malloc((size_t)nn * sizeof *pe);
  int* pn = malloc((size_t)nn * sizeof *pn);
  int* q = malloc((size_t)nn * sizeof *q);
  char* use = calloc((size_t)ne, 1);
  if (!deg || !first || !par || !pe || !pn || !q || !use) {
    rc = tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory", g->name);
    goto done;
  }
  // every node joins edges of one domain
  for (int k = 0; k < nn; k++) first[k] = -1;
  for (int k = 0; k < ne && !rc; k++) {
    const Edge* e = &g->e[k];
    int ends[2] = {e->from, e->to};
    for (int j = 0; j < 2 && !rc; j++) {
      int v = ends[j];
      deg[v]++;
      if (first[v] < 0)
        first[v] = k;
      else if (g->e[first[v]].domain != e->domain)
        rc = tv_error_set(err, TV_ERR_INVALID,
                          "%s: node '%s' joins edges of different domains: '%s' and '%s' (a "
                          "transducer couples domains)",
                          g->name, g->node[v], g->e[first[v]].name, e->name);
    }
  }
  // a node that only one edge reaches leaves that edge's through variable nowhere to go
  for (int v = 0; v < nn && !rc; v++)
    if (deg[v] == 1)
      rc = tv_error_set(err, TV_ERR_INVALID,
                        "%s: node '%s' is dangling: only edge '%s' reaches it (its through "
                        "variable has nowhere to go)",
                        g->name, g->node[v], g->e[first[v]].name);
  if (rc) goto done;
  // a loop of across sources over-determines their across variables
  for (int k = 0; k < nn; k++) par[k] = k;
  for (int k = 0; k < ne && !rc; k++) {
    const Edge* e = &g->e[k];
    if (!is_across_driver(e)) continue;
    int a = uf_find(par, e->from), b = uf_find(par, e->to);
    if (a == b) {
      char names[TV_ERROR_LEN / 2] = "";
      add_name(names, sizeof names, e->name);
      forest_path(g, use, e->to, e->from, names, sizeof names, pe, pn, q);
      rc = tv_error_set(err, TV_ERR_INVALID,
                        "%s: a loop of %s: %s (their across variables are over-determined)",
                        g->name, across_source_word(e->domain), names);
    } else {
      par[a] = b;
      use[k] = 1;
    }
  }
  if (rc) goto done;
  // a cutset of through sources over-determines their through variables
  for (int k = 0; k < nn; k++) par[k] = k;
  for (int k = 0; k < ne; k++) {
    const Edge* e = &g->e[k];
    if (e->type == TV_EV_THROUGH_SOURCE) continue;
    par[uf_find(par, e->from)] = uf_find(par, e->to);
  }
  for (int k = 0; k < ne && !rc; k++) {
    const Edge* e = &g->e[k];
    if (e->type != TV_EV_THROUGH_SOURCE) continue;
    int side = uf_find(par, e->from);
    if (side == uf_find(par, e->to)) continue;
    char names[TV_ERROR_LEN / 2] = "";
    for (int j = 0; j < ne; j++) {
      const Edge* f = &g->e[j];
      if (f->type == TV_EV_THROUGH_SOURCE &&
          ((uf_find(par, f->from) == side) != (uf_find(par, f->to) == side)))
        add_name(names, sizeof names, f->name);
    }
    rc = tv_error_set(err, TV_ERR_INVALID,
                      "%s: a cutset of %s: %s (their through variables are over-determined)",
                      g->name, through_source_word(e->domain), names);
  }
done:
  free(deg);
  free(first);
  free(par);
  free(pe);
  free(pn);
  free(q);
  free(use);
  return rc;
}

/* ------------------------------------------------------------------ assembly */

/* preference for an edge's across variable to be independent (a tree branch) */
static int across_priority(const Edge* e) {
  switch (e->type) {
    case TV_EV_ACROSS_SOURCE:
    case TV_EV_OCV:
      return 6;
    case TV_EV_CAPACITOR:
      return 5;
    case TV_EV_RESISTOR:
    case TV_EV_DAMPER:
      return 4;
    case TV_EV_GYRATOR:
      return 3;
    case TV_EV_TRANSDUCER:
      return 2;
    case TV_EV_INDUCTOR:
      return 1;
    case TV_EV_THROUGH_SOURCE:
      return 0;
  }
  return 0;
}

/* preference for an edge's through variable to be independent (a chord) */
static int through_priority(const Edge* e) {
  switch (e->type) {
    case TV_EV_THROUGH_SOURCE:
      return 6;
    case TV_EV_INDUCTOR:
      return 5;
    case TV_EV_RESISTOR:
    case TV_EV_DAMPER:
      return 4;
    case TV_EV_GYRATOR:
      return 3;
    case TV_EV_TRANSDUCER:
      return 2;
    case TV_EV_CAPACITOR:
      return 1;
    case TV_EV_ACROSS_SOURCE:
    case TV_EV_OCV:
      return 0;
  }
  return 0;
}

/* Gauss-Jordan elimination of homogeneous relations G v = 0 (m rows over n columns). Columns
 * are tried as pivots in the order `order` (least wanted as independent first), so the free
 * columns left are the most wanted. On return R (n x nfree) maps the free columns to all:
 * v = R v_free, and free[] lists them. Returns the number of free columns, or -1 when a row is
 * redundant (its index in *bad_row). */
static int eliminate(double* G, int m, int n, const int* order, double* R, int* free_cols,
                     int* bad_row) {
  int* pivot_row = malloc((size_t)n * sizeof *pivot_row);
  int* row_used = calloc((size_t)(m > 0 ? m : 1), sizeof *row_used);
  if (!pivot_row || !row_used) {
    free(pivot_row);
    free(row_used);
    return -2;
  }
  for (int c = 0; c < n; c++) pivot_row[c] = -1;
  // rows scaled to a largest entry of one, so one threshold serves them all
  for (int r = 0; r < m; r++) {
    double mx = 0;
    for (int c = 0; c < n; c++) mx = fmax(mx, fabs(G[r * n + c]));
    if (mx > 0)
      for (int c = 0; c < n; c++) G[r * n + c] /= mx;
  }
  const double tol = 1e-10;
  for (int oi = 0; oi < n; oi++) {
    int c = order[oi], best = -1;
    double bv = tol;
    for (int r = 0; r < m; r++)
      if (!row_used[r] && fabs(G[r * n + c]) > bv) {
        bv = fabs(G[r * n + c]);
        best = r;
      }
    if (best < 0) continue;
    row_used[best] = 1;
    pivot_row[c] = best;
    double p = G[best * n + c];
    for (int j = 0; j < n; j++) G[best * n + j] /= p;
    for (int r = 0; r < m; r++) {
      if (r == best) continue;
      double f = G[r * n + c];
      if (f != 0.0)
        for (int j = 0; j < n; j++) G[r * n + j] -= f * G[best * n + j];
    }
  }
  int nfree = 0, rc = 0;
  for (int r = 0; r < m; r++)
    if (!row_used[r]) {
      *bad_row = r;
      rc = -1;
    }
  if (rc == 0) {
    for (int c = 0; c < n; c++)
      if (pivot_row[c] < 0) free_cols[nfree++] = c;
    for (int c = 0; c < n; c++)
      for (int f = 0; f < nfree; f++) {
        int fc = free_cols[f];
        double v;
        if (pivot_row[c] < 0)
          v = (c == fc) ? 1.0 : 0.0;
        else
          v = -G[pivot_row[c] * n + fc];
        R[c * nfree + f] = v;
      }
    rc = nfree;
  }
  free(pivot_row);
  free(row_used);
  return rc;
}

/* sort indices idx[0..n) by key ascending, ties by index (insertion sort: small n) */
static void sort_by(int* idx, const int* key, int n) {
  for (int i = 1; i < n; i++) {
    int v = idx[i], j = i - 1;
    while (j >= 0 && (key[idx[j]] > key[v] || (key[idx[j]] == key[v] && idx[j] > v))) {
      idx[j + 1] = idx[j];
      j--;
    }
    idx[j + 1] = v;
  }
}

int tv_ev_graph_commit(tvEvGraph* g, tvError* err) {
  if (g->committed) return TV_OK;
  int rc = check_topology(g, err);
  if (rc) return rc;
  int ne = g->ne, nn = g->nn;
  // work arrays of the assembly
  int* order = calloc((size_t)ne, sizeof *order);
  int* key = calloc((size_t)ne, sizeof *key);
  int* par = malloc((size_t)nn * sizeof *par);
  int* tpos = malloc((size_t)ne * sizeof *tpos); /* edge -> position among tree / chord edges */
  int* up_edge = malloc((size_t)nn * sizeof *up_edge);
  int* up_node = malloc((size_t)nn * sizeof *up_node);
  int* depth = malloc((size_t)nn * sizeof *depth);
  int* queue = malloc((size_t)nn * sizeof *queue);
  double *Xt = NULL, *Yc = NULL, *G = NULL, *R = NULL;
  int* freec = NULL;
  if (!order || !key || !par || !tpos || !up_edge || !up_node || !depth || !queue) {
    rc = tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory", g->name);
    goto done;
  }
  // normal tree (Kruskal): across drivers first, then capacitive, resistive, transducer,
  // inductive edges; through sources never when avoidable
  for (int k = 0; k < ne; k++) {
    order[k] = k;
    key[k] = -across_priority(&g->e[k]);
  }
  sort_by(order, key, ne);
  for (int k = 0; k < nn; k++) par[k] = k;
  g->ntree = g->nchord = 0;
  for (int oi = 0; oi < ne; oi++) {
    Edge* e = &g->e[order[oi]];
    int a = uf_find(par, e->from), b = uf_find(par, e->to);
    e->tree = a != b;
    if (e->tree) par[a] = b;
  }
  for (int k = 0; k < ne; k++) {
    if (g->e[k].tree)
      tpos[k] = g->ntree++;
    else
      tpos[k] = g->nchord++;
  }
  int nt = g->ntree, nc = g->nchord;
  g->tree_edges = malloc((size_t)(nt ? nt : 1) * sizeof(int));
  g->chord_edges = malloc((size_t)(nc ? nc : 1) * sizeof(int));
  g->B = calloc((size_t)(nc ? nc : 1) * ne, sizeof(double));
  g->Q = calloc((size_t)(nt ? nt : 1) * ne, sizeof(double));
  Xt = calloc((size_t)ne * (nt ? nt : 1), sizeof(double));
  Yc = calloc((size_t)ne * (nc ? nc : 1), sizeof(double));
  if (!g->tree_edges || !g->chord_edges || !g->B || !g->Q || !Xt || !Yc) {
    rc = tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory", g->name);
    goto done;
  }
  for (int k = 0; k < ne; k++) {
    if (g->e[k].tree)
      g->tree_edges[tpos[k]] = k;
    else
      g->chord_edges[tpos[k]] = k;
  }
  // root every tree of the forest: parent edge and depth of each node
  for (int k = 0; k < nn; k++) depth[k] = -1;
  for (int root = 0; root < nn; root++) {
    if (depth[root] >= 0) continue;
    int head = 0, tail = 0;
    queue[tail++] = root;
    depth[root] = 0;
    up_edge[root] = -1;
    up_node[root] = -1;
    while (head < tail) {
      int u = queue[head++];
      for (int k = 0; k < ne; k++) {
        const Edge* e = &g->e[k];
        if (!e->tree) continue;
        int w = e->from == u ? e->to : e->to == u ? e->from : -1;
        if (w >= 0 && depth[w] < 0) {
          depth[w] = depth[u] + 1;
          up_edge[w] = k;
          up_node[w] = u;
          queue[tail++] = w;
        }
      }
    }
  }
  // fundamental circuit of each chord c (from a to b): the chord, then the tree path from b
  // back to a. A tree edge met along its own direction enters with +1. KVL: B x = 0; the
  // cutsets follow from orthogonality: Q = [I, -B_t^T]
  for (int ci = 0; ci < nc; ci++) {
    int c = g->chord_edges[ci];
    const Edge* ch = &g->e[c];
    double* Brow = &g->B[(size_t)ci * ne];
    Brow[c] = 1.0;
    int u = ch->to, w = ch->from;
    // climb from both ends to their common ancestor
    while (u != w) {
      if (depth[u] >= depth[w]) {
        // step u -> parent(u), along the loop's direction (from b towards a)
        int t = up_edge[u];
        Brow[t] = g->e[t].from == u ? 1.0 : -1.0;
        u = up_node[u];
      } else {
        // w's side is walked against the loop: the loop goes parent(w) -> w
        int t = up_edge[w];
        Brow[t] = g->e[t].from == up_node[w] ? 1.0 : -1.0;
        w = up_node[w];
      }
    }
  }
  for (int ti = 0; ti < nt; ti++) {
    int t = g->tree_edges[ti];
    double* Qrow = &g->Q[(size_t)ti * ne];
    Qrow[t] = 1.0;
    for (int ci = 0; ci < nc; ci++) Qrow[g->chord_edges[ci]] = -g->B[(size_t)ci * ne + t];
  }
  // every across variable from the tree's (circuit equations), every through variable from
  // the chords' (cutset equations)
  for (int k = 0; k < ne; k++) {
    if (g->e[k].tree) {
      Xt[k * nt + tpos[k]] = 1.0;
      for (int ci = 0; ci < nc; ci++)
        Yc[k * nc + ci] = -g->Q[(size_t)tpos[k] * ne + g->chord_edges[ci]];
    } else {
      Yc[k * nc + tpos[k]] = 1.0;
      for (int ti = 0; ti < nt; ti++)
        Xt[k * nt + ti] = -g->B[(size_t)tpos[k] * ne + g->tree_edges[ti]];
    }
  }
  // the transducers' relations: x_a - k x_b = 0 over the tree's across variables and
  // y_b + k y_a = 0 over the chords' through variables, eliminated by priority
  int np = 0;
  for (int k = 0; k < ne; k++)
    if (g->e[k].type == TV_EV_TRANSDUCER && !g->e[k].port_b) np++;
  for (int side = 0; side < 2 && !rc; side++) {
    int n = side == 0 ? nt : nc;
    const double* M = side == 0 ? Xt : Yc;
    G = calloc((size_t)(np ? np : 1) * (n ? n : 1), sizeof *G);
    R = calloc((size_t)(n ? n : 1) * (n ? n : 1), sizeof *R);
    freec = malloc((size_t)(n ? n : 1) * sizeof *freec);
    int* rows_edge = malloc((size_t)(np ? np : 1) * sizeof *rows_edge);
    if (!G || !R || !freec || !rows_edge) {
      free(rows_edge);
      rc = tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory", g->name);
      break;
    }
    int r = 0;
    for (int k = 0; k < ne; k++) {
      const Edge* e = &g->e[k];
      if (e->type != TV_EV_TRANSDUCER || e->port_b) continue;
      int a = k, b = e->pair;
      for (int j = 0; j < n; j++)
        G[r * n + j] = side == 0 ? M[a * n + j] - e->value * M[b * n + j]
                                 : M[b * n + j] + e->value * M[a * n + j];
      rows_edge[r++] = k;
    }
    // pivots (dependent variables) taken from the least wanted independent ones first
    int* ord = malloc((size_t)(n ? n : 1) * sizeof *ord);
    int* kk = malloc((size_t)(n ? n : 1) * sizeof *kk);
    if (!ord || !kk) {
      free(ord);
      free(kk);
      free(rows_edge);
      rc = tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory", g->name);
      break;
    }
    for (int j = 0; j < n; j++) {
      int edge = side == 0 ? g->tree_edges[j] : g->chord_edges[j];
      ord[j] = j;
      kk[j] = side == 0 ? across_priority(&g->e[edge]) : through_priority(&g->e[edge]);
    }
    sort_by(ord, kk, n);
    int bad = -1;
    int nf = eliminate(G, np, n, ord, R, freec, &bad);
    free(ord);
    free(kk);
    if (nf == -2)
      rc = tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory", g->name);
    else if (nf < 0) {
      const Edge* e = &g->e[rows_edge[bad]];
      rc = tv_error_set(err, TV_ERR_INVALID,
                        "%s: transducer '%s'/'%s': its %s relation is implied by the rest of the "
                        "graph (a loop or cutset through transducers that closes on itself)",
                        g->name, e->name, g->e[e->pair].name, side == 0 ? "across" : "through");
    }
    free(rows_edge);
    if (rc) break;
    // T = M R: every edge's variable from the free ones
    double* T = calloc((size_t)ne * (nf ? nf : 1), sizeof *T);
    int* fe = malloc((size_t)(nf ? nf : 1) * sizeof *fe);
    if (!T || !fe) {
      free(T);
      free(fe);
      rc = tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory", g->name);
      break;
    }
    for (int k = 0; k < ne; k++)
      for (int f = 0; f < nf; f++) {
        double s = 0;
        for (int j = 0; j < n; j++) s += M[k * n + j] * R[j * nf + f];
        // exact zeros where rounding leaves dust: the structure tests below rely on them
        T[k * nf + f] = fabs(s) < 1e-13 ? 0.0 : s;
      }
    for (int f = 0; f < nf; f++)
      fe[f] = side == 0 ? g->tree_edges[freec[f]] : g->chord_edges[freec[f]];
    if (side == 0) {
      g->Tx = T;
      g->xf_edge = fe;
      g->nxf = nf;
    } else {
      g->Ty = T;
      g->yf_edge = fe;
      g->nyf = nf;
    }
    free(G);
    free(R);
    free(freec);
    G = R = NULL;
    freec = NULL;
  }
  if (rc) goto done;
  // laws: one per edge except transducer ports; internal states of OCV elements
  g->nlaw = 0;
  g->nz = 0;
  for (int k = 0; k < ne; k++) {
    Edge* e = &g->e[k];
    e->law = e->type == TV_EV_TRANSDUCER ? -1 : g->nlaw++;
    e->z = e->type == TV_EV_OCV ? g->nz++ : -1;
  }
  if (g->nxf + g->nyf != g->nlaw) {
    rc = tv_error_set(err, TV_ERR_INVALID,
                      "%s: %d independent variables for %d element laws: the graph's equations do "
                      "not close",
                      g->name, g->nxf + g->nyf, g->nlaw);
    goto done;
  }
  g->nu = g->nxf + g->nyf + g->nz;
  g->z_edge = malloc((size_t)(g->nz ? g->nz : 1) * sizeof(int));
  g->idv = calloc((size_t)g->nu, sizeof(double));
  g->u0 = calloc((size_t)g->nu, sizeof(double));
  g->u = calloc((size_t)g->nu, sizeof(double));
  g->up = calloc((size_t)g->nu, sizeof(double));
  g->wx = calloc((size_t)ne, sizeof(double));
  g->wxd = calloc((size_t)ne, sizeof(double));
  g->wy = calloc((size_t)ne, sizeof(double));
  g->wyd = calloc((size_t)ne, sizeof(double));
  if (!g->z_edge || !g->idv || !g->u0 || !g->u || !g->up || !g->wx || !g->wxd || !g->wy ||
      !g->wyd) {
    rc = tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory", g->name);
    goto done;
  }
  for (int k = 0; k < ne; k++)
    if (g->e[k].z >= 0) g->z_edge[g->e[k].z] = k;
  // index one: a capacitive element whose across a source forces, or an inductive one whose
  // through a through source forces, has no state of its own
  for (int k = 0; k < ne && !rc; k++) {
    const Edge* e = &g->e[k];
    if (e->type == TV_EV_CAPACITOR) {
      for (int f = 0; f < g->nxf; f++) {
        if (g->Tx[k * g->nxf + f] == 0.0) continue;
        const Edge* s = &g->e[g->xf_edge[f]];
        if (is_across_driver(s))
          rc = tv_error_set(err, TV_ERR_INVALID,
                            "%s: capacitive edge '%s' is in a loop with the across source '%s': "
                            "its across is forced, so it has no state (add a resistance)",
                            g->name, e->name, s->name);
        else
          g->idv[f] = 1.0;
      }
    } else if (e->type == TV_EV_INDUCTOR) {
      for (int f = 0; f < g->nyf; f++) {
        if (g->Ty[k * g->nyf + f] == 0.0) continue;
        const Edge* s = &g->e[g->yf_edge[f]];
        if (s->type == TV_EV_THROUGH_SOURCE)
          rc = tv_error_set(err, TV_ERR_INVALID,
                            "%s: inductive edge '%s' is in a cutset with the through source '%s': "
                            "its through is forced, so it has no state (add a conductance)",
                            g->name, e->name, s->name);
        else
          g->idv[g->nxf + f] = 1.0;
      }
    }
  }
  if (rc) goto done;
  for (int z = 0; z < g->nz; z++) g->idv[g->nxf + g->nyf + z] = 1.0;
  // initial values: states from the elements, sources at their values (a good first guess)
  for (int f = 0; f < g->nxf; f++) {
    const Edge* e = &g->e[g->xf_edge[f]];
    if (e->type == TV_EV_CAPACITOR && isfinite(e->initial))
      g->u0[f] = e->initial;
    else if (e->type == TV_EV_ACROSS_SOURCE && e->input < 0)
      g->u0[f] = e->value;
  }
  for (int f = 0; f < g->nyf; f++) {
    const Edge* e = &g->e[g->yf_edge[f]];
    if (e->type == TV_EV_INDUCTOR && isfinite(e->initial))
      g->u0[g->nxf + f] = e->initial;
    else if (e->type == TV_EV_THROUGH_SOURCE && e->input < 0)
      g->u0[g->nxf + f] = e->value;
  }
  for (int z = 0; z < g->nz; z++) {
    const Edge* e = &g->e[g->z_edge[z]];
    g->u0[g->nxf + g->nyf + z] = isfinite(e->initial) ? e->initial : 1.0;
  }
  // initial values given on dependent states must agree with the independent ones
  for (int k = 0; k < ne && !rc; k++) {
    const Edge* e = &g->e[k];
    if (!isfinite(e->initial)) continue;
    double v = 0;
    if (e->type == TV_EV_CAPACITOR) {
      for (int f = 0; f < g->nxf; f++) v += g->Tx[k * g->nxf + f] * g->u0[f];
    } else if (e->type == TV_EV_INDUCTOR) {
      for (int f = 0; f < g->nyf; f++) v += g->Ty[k * g->nyf + f] * g->u0[g->nxf + f];
    } else {
      continue;
    }
    if (fabs(v - e->initial) > 1e-9 * (1 + fabs(e->initial)))
      rc = tv_error_set(err, TV_ERR_INVALID,
                        "%s: edge '%s': initial value %g disagrees with %g implied by the states "
                        "it is tied to",
                        g->name, e->name, e->initial, v);
  }
  if (rc) goto done;
  g->committed = 1;
done:
  free(order);
  free(key);
  free(par);
  free(tpos);
  free(up_edge);
  free(up_node);
  free(depth);
  free(queue);
  free(Xt);
  free(Yc);
  free(G);
  free(R);
  free(freec);
  return rc;
}

/* ------------------------------------------------------------------ evaluation */

static void expand(const tvEvGraph* g, const double* u, const double* up, double* x, double* xd,
                   double* y, double* yd) {
  int ne = g->ne, nx = g->nxf, ny = g->nyf;
  for (int k = 0; k < ne; k++) {
    double a = 0, ad = 0, b = 0, bd = 0;
    const double* tx = &g->Tx[k * nx];
    for (int f = 0; f < nx; f++) {
      a += tx[f] * u[f];
      if (up) ad += tx[f] * up[f];
    }
    const double* ty = &g->Ty[k * ny];
    for (int f = 0; f < ny; f++) {
      b += ty[f] * u[nx + f];
      if (up) bd += ty[f] * up[nx + f];
    }
    x[k] = a;
    y[k] = b;
    if (xd) xd[k] = ad;
    if (yd) yd[k] = bd;
  }
}

static double source_value(const tvEvGraph* g, const Edge* e) {
  return e->input >= 0 ? g->inputs[e->input] : e->value;
}

int tv_ev_graph_residual(tvEvGraph* g, double t, const double* u, const double* up, double* res) {
  (void)t;
  double *x = g->wx, *xd = g->wxd, *y = g->wy, *yd = g->wyd;
  expand(g, u, up, x, xd, y, yd);
  const double* z = u + g->nxf + g->nyf;
  const double* zd = up + g->nxf + g->nyf;
  for (int k = 0; k < g->ne; k++) {
    const Edge* e = &g->e[k];
    if (e->law < 0) continue;
    double r = 0;
    switch (e->type) {
      case TV_EV_ACROSS_SOURCE:
        r = x[k] - source_value(g, e);
        break;
      case TV_EV_THROUGH_SOURCE:
        r = y[k] - source_value(g, e);
        break;
      case TV_EV_RESISTOR:
        r = x[k] - e->value * y[k];
        break;
      case TV_EV_DAMPER:
        r = y[k] - e->value * x[k] - e->coulomb * tanh(x[k] / e->coulomb_speed);
        break;
      case TV_EV_CAPACITOR:
        r = e->value * xd[k] - y[k];
        break;
      case TV_EV_INDUCTOR:
        r = e->value * yd[k] - x[k];
        break;
      case TV_EV_OCV: {
        double soc = z[e->z];
        r = x[k] - tv_ev_spline_eval(&g->spl[e->ocv], soc, NULL);
        // y flows from + to - inside the element: > 0 while the pack charges
        double ys = y[k] > 0 ? y[k] * e->eta_c : y[k] / e->eta_d;
        res[g->nlaw + e->z] = zd[e->z] - ys / (3600.0 * e->capacity_Ah);
        break;
      }
      case TV_EV_GYRATOR:
        if (!e->port_b)
          r = x[k] - e->value * y[e->pair];
        else
          r = x[k] + e->value * y[e->pair];
        break;
      case TV_EV_TRANSDUCER:
        break;
    }
    res[e->law] = r;
  }
  for (int k = 0; k < g->nu; k++)
    if (!isfinite(res[k])) return 1;
  return 0;
}

static int graph_res(double t, const double* u, const double* up, double* res, void* user) {
  return tv_ev_graph_residual(user, t, u, up, res);
}

void tv_ev_graph_ids(const tvEvGraph* g, double* id) {
  memcpy(id, g->idv, (size_t)g->nu * sizeof *id);
}

void tv_ev_graph_initial(const tvEvGraph* g, double* u) {
  memcpy(u, g->u0, (size_t)g->nu * sizeof *u);
}

int tv_ev_graph_set_input(tvEvGraph* g, int k, double value) {
  if (k < 0 || k >= TV_EV_GRAPH_INPUTS || !isfinite(value)) return TV_ERR_INVALID;
  g->inputs[k] = value;
  return TV_OK;
}

int tv_ev_graph_start(tvEvGraph* g, double t0, double rtol, double atol, tvError* err) {
  if (!g->committed) return tv_error_set(err, TV_ERR_INVALID, "%s: start before commit", g->name);
  tv_ev_dae_destroy(g->dae);
  double* yp0 = calloc((size_t)g->nu, sizeof *yp0);
  if (!yp0) return tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory", g->name);
  g->dae = tv_ev_dae_create(g->nu, graph_res, g, rtol, atol, g->idv, t0, g->u0, yp0, err);
  free(yp0);
  if (!g->dae) return err ? err->code : TV_ERR_NUMERIC;
  int rc = tv_ev_dae_init(g->dae, t0 + 1e-3, g->u, g->up, err);
  if (rc) {
    char m[TV_ERROR_LEN];
    snprintf(m, sizeof m, "%s", err ? err->msg : "");
    return tv_error_set(err, rc, "%s: %s", g->name, m);
  }
  g->t = t0;
  return TV_OK;
}

int tv_ev_graph_advance(tvEvGraph* g, double tout, tvError* err) {
  if (!g->dae) return tv_error_set(err, TV_ERR_INVALID, "%s: advance before start", g->name);
  return tv_ev_dae_advance(g->dae, tout, &g->t, g->u, g->up, err);
}

double tv_ev_graph_time(const tvEvGraph* g) {
  return g->t;
}

static double edge_value(const tvEvGraph* g, int edge, int through) {
  if (edge < 0 || edge >= g->ne || !g->committed) return NAN;
  double s = 0;
  if (!through)
    for (int f = 0; f < g->nxf; f++) s += g->Tx[edge * g->nxf + f] * g->u[f];
  else
    for (int f = 0; f < g->nyf; f++) s += g->Ty[edge * g->nyf + f] * g->u[g->nxf + f];
  return s;
}

double tv_ev_graph_across(const tvEvGraph* g, int edge) {
  return edge_value(g, edge, 0);
}
double tv_ev_graph_through(const tvEvGraph* g, int edge) {
  return edge_value(g, edge, 1);
}

double tv_ev_graph_internal(const tvEvGraph* g, int edge) {
  if (edge < 0 || edge >= g->ne || g->e[edge].z < 0 || !g->committed) return NAN;
  return g->u[g->nxf + g->nyf + g->e[edge].z];
}

double tv_ev_graph_power_sum(const tvEvGraph* g) {
  double s = 0;
  for (int k = 0; k < g->ne; k++) s += edge_value(g, k, 0) * edge_value(g, k, 1);
  return s;
}

double tv_ev_graph_orthogonality(const tvEvGraph* g) {
  double worst = 0;
  for (int c = 0; c < g->nchord; c++)
    for (int t = 0; t < g->ntree; t++) {
      double s = 0;
      for (int k = 0; k < g->ne; k++)
        s += g->B[(size_t)c * g->ne + k] * g->Q[(size_t)t * g->ne + k];
      worst = fmax(worst, fabs(s));
    }
  return worst;
}

int tv_ev_graph_edge_count(const tvEvGraph* g) {
  return g->ne;
}

int tv_ev_graph_find(const tvEvGraph* g, const char* name) {
  for (int k = 0; k < g->ne; k++)
    if (strcmp(g->e[k].name, name) == 0) return k;
  return -1;
}

const char* tv_ev_graph_edge_name(const tvEvGraph* g, int edge) {
  return edge >= 0 && edge < g->ne ? g->e[edge].name : NULL;
}

int tv_ev_graph_unknowns(const tvEvGraph* g) {
  return g->nu;
}
int tv_ev_graph_tree_size(const tvEvGraph* g) {
  return g->ntree;
}
int tv_ev_graph_in_tree(const tvEvGraph* g, int edge) {
  return edge >= 0 && edge < g->ne ? g->e[edge].tree : 0;
}

void tv_ev_graph_describe(const tvEvGraph* g, FILE* f) {
  fprintf(f, "graph %s: %d nodes, %d edges\n", g->name, g->nn, g->ne);
  for (int k = 0; k < g->ne; k++) {
    const Edge* e = &g->e[k];
    fprintf(f, "  %-14s %-14s %s -> %s  %s\n", e->name, type_name(e->type), g->node[e->from],
            g->node[e->to], e->tree ? "tree branch" : "chord");
  }
  if (!g->committed) return;
  fprintf(f, "unknowns (%d):", g->nu);
  for (int k = 0; k < g->nxf; k++)
    fprintf(f, " x(%s)%s", g->e[g->xf_edge[k]].name, g->idv[k] > 0 ? "'" : "");
  for (int k = 0; k < g->nyf; k++)
    fprintf(f, " y(%s)%s", g->e[g->yf_edge[k]].name, g->idv[g->nxf + k] > 0 ? "'" : "");
  for (int k = 0; k < g->nz; k++) fprintf(f, " soc(%s)'", g->e[g->z_edge[k]].name);
  fprintf(f, "\n  (' marks a differential unknown; the rest are algebraic)\n");
}
