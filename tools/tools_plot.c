/* tools_plot.c: the PLplot adapter: line plots to PNG through the cairo driver (or Qt's,
 * headless, when cairo's is missing). */
#define _POSIX_C_SOURCE 200809L
#include "tools_plot.h"

#include <math.h>
#include <plplot/plplot.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

/* the first PNG device this PLplot has */
static const char* png_device(void) {
  // the caller owns the arrays; n is their size on the way in, the count on the way out
  const char* menu_store[256];
  const char* name_store[256];
  const char** menu = menu_store;
  const char** names = name_store;
  int n = 256;
  plgDevs(&menu, &names, &n);
  const char* pick = NULL;
  for (int k = 0; k < n; k++)
    if (strcmp(names[k], "pngcairo") == 0) return "pngcairo";
  for (int k = 0; k < n; k++)
    if (strcmp(names[k], "pngqt") == 0) pick = "pngqt";
  return pick;
}

static void range(const tvPlotSeries* s, int ns, double* x0, double* x1, double* y0, double* y1) {
  *x0 = *y0 = INFINITY;
  *x1 = *y1 = -INFINITY;
  for (int k = 0; k < ns; k++)
    for (int i = 0; i < s[k].n; i++) {
      if (!isfinite(s[k].x[i]) || !isfinite(s[k].y[i])) continue;
      *x0 = fmin(*x0, s[k].x[i]);
      *x1 = fmax(*x1, s[k].x[i]);
      *y0 = fmin(*y0, s[k].y[i]);
      *y1 = fmax(*y1, s[k].y[i]);
    }
  if (!(*x1 > *x0)) {
    *x0 = isfinite(*x0) ? *x0 - 1 : 0;
    *x1 = *x0 + 2;
  }
  if (!(*y1 > *y0)) {
    double c = isfinite(*y0) ? *y0 : 0;
    *y0 = c - 1;
    *y1 = c + 1;
  }
  // a margin above and below, so the curves do not sit on the frame
  double m = 0.06 * (*y1 - *y0);
  *y0 -= m;
  *y1 += m;
}

int tv_plot_png(const char* path, int width, int height, const tvPlotPanel* panels, int npanels,
                tvError* err) {
  const char* dev = png_device();
  if (!dev)
    return tv_error_set(err, TV_ERR_UNSUPPORTED,
                        "%s: PLplot has no PNG driver (install plplot-driver-cairo)", path);
  // the Qt driver needs a platform even for files: the headless one
  if (strcmp(dev, "pngqt") == 0) setenv("QT_QPA_PLATFORM", "offscreen", 0);
  char tmp[4096], geom[64];
  snprintf(tmp, sizeof tmp, "%s.tmp.%ld", path, (long)getpid());
  snprintf(geom, sizeof geom, "%dx%d", width, height);
  plsdev(dev);
  plsfnam(tmp);
  plsetopt("geometry", geom);
  // white page, dark lines
  plscolbg(255, 255, 255);
  plinit();
  plscol0(1, 0, 0, 0);
  plscol0(2, 31, 90, 200);
  plscol0(3, 210, 40, 40);
  plscol0(4, 30, 150, 60);
  plscol0(5, 230, 140, 20);
  plscol0(15, 90, 90, 90);
  plssub(1, npanels);
  for (int p = 0; p < npanels; p++) {
    const tvPlotPanel* P = &panels[p];
    double x0, x1, y0, y1;
    range(P->series, P->nseries, &x0, &x1, &y0, &y1);
    pladv(0);
    plvsta();
    plwind(x0, x1, y0, y1);
    plcol0(15);
    plwidth(0.5);
    plbox("g", 0.0, 0, "g", 0.0, 0);
    plcol0(1);
    plwidth(1.0);
    plbox("bcnst", 0.0, 0, "bcnstv", 0.0, 0);
    pllab(P->xlabel, P->ylabel, P->title);
    for (int k = 0; k < P->nseries; k++) {
      const tvPlotSeries* s = &P->series[k];
      if (s->n < 2) continue;
      plcol0(s->color > 0 && s->color < 15 ? s->color : 1);
      plwidth(1.6);
      plline(s->n, s->x, s->y);
      if (s->label) {
        // legend: a short line and the label in the upper left corner
        double lx = x0 + 0.02 * (x1 - x0), ly = y1 - (0.08 + 0.08 * k) * (y1 - y0);
        double xs[2] = {lx, lx + 0.05 * (x1 - x0)}, ys[2] = {ly, ly};
        plline(2, xs, ys);
        plcol0(1);
        plptex(lx + 0.06 * (x1 - x0), ly, 1.0, 0.0, 0.0, s->label);
      }
    }
  }
  plend();
  if (access(tmp, F_OK) != 0)
    return tv_error_set(err, TV_ERR_IO, "%s: the PNG driver wrote nothing", path);
  if (rename(tmp, path) != 0) {
    remove(tmp);
    return tv_error_set(err, TV_ERR_IO, "%s: cannot rename the plot into place", path);
  }
  return TV_OK;
}
