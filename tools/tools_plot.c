/* tools_plot.c: PNG line plots with PLplot's cairo driver. */
#include "tools_plot.h"

#include <math.h>
#include <plplot/plplot.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

int tv_plot_png(const char* path, const tvPanel* panels, int npanels, int width, int height,
                tvError* err) {
  char tmp[4096];
  if (snprintf(tmp, sizeof tmp, "%s.tmp.%ld.png", path, (long)getpid()) >= (int)sizeof tmp)
    return tv_error_set(err, TV_ERR_INVALID, "%s: path too long", path);
  char geom[64];
  snprintf(geom, sizeof geom, "%dx%d", width, height);
  plsstrm(0);
  plsdev("pngcairo");
  plsfnam(tmp);
  plsetopt("geometry", geom);
  plscolbg(255, 255, 255);
  plinit();
  plssub(1, npanels);
  plscol0(0, 255, 255, 255);
  plscol0(1, 0, 0, 0);
  const int colours[6][3] = {{31, 119, 180}, {214, 39, 40}, {44, 160, 44}, {148, 103, 189},
                             {255, 127, 14}, {23, 190, 207}};
  for (int p = 0; p < npanels; p++) {
    const tvPanel* pn = &panels[p];
    double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
    for (int s = 0; s < pn->nseries; s++)
      for (int k = 0; k < pn->series[s].n; k++) {
        double x = pn->series[s].x[k], y = pn->series[s].y[k];
        if (!isfinite(x) || !isfinite(y)) continue;
        x0 = fmin(x0, x);
        x1 = fmax(x1, x);
        y0 = fmin(y0, y);
        y1 = fmax(y1, y);
      }
    if (!(x1 > x0)) x1 = x0 + 1, x0 -= 1;
    if (!(y1 > y0)) y1 = y0 + 1, y0 -= 1;
    double pad = 0.05 * (y1 - y0);
    plcol0(1);
    plenv(x0, x1, y0 - pad, y1 + pad, 0, 0);
    pllab(pn->xlabel, pn->ylabel, pn->title);
    for (int s = 0; s < pn->nseries; s++) {
      const tvSeries* se = &pn->series[s];
      plscol0(2 + s % 6, colours[s % 6][0], colours[s % 6][1], colours[s % 6][2]);
      plcol0(2 + s % 6);
      plwidth(2.0);
      plline(se->n, se->x, se->y);
      if (se->points) plpoin(se->n, se->x, se->y, 17);
      // the legend: a short label in the series' colour, one line per series
      if (se->label) plmtex("t", -1.5 - 1.4 * s, 0.02, 0.0, se->label);
    }
    plcol0(1);
    plwidth(1.0);
  }
  plend1();
  if (access(tmp, F_OK) != 0)
    return tv_error_set(err, TV_ERR_IO, "%s: the plot driver wrote nothing", path);
  if (rename(tmp, path) != 0) {
    remove(tmp);
    return tv_error_set(err, TV_ERR_IO, "%s: cannot rename the finished plot", path);
  }
  return TV_OK;
}
