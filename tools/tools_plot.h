/* tools_plot.h: line plots written as PNG through PLplot (cairo), to a temporary file that is
 * renamed when complete. */
#ifndef TV_TOOLS_PLOT_H
#define TV_TOOLS_PLOT_H

#include "tv_base.h"

typedef struct tvSeries {
  const char* label;
  const double* x;
  const double* y;
  int n;
  int points; /* 1: markers as well as the line */
} tvSeries;

typedef struct tvPanel {
  const char* title;
  const char* xlabel;
  const char* ylabel;
  const tvSeries* series;
  int nseries;
} tvPanel;

/* Panels stacked top to bottom in one PNG of width x height pixels. */
int tv_plot_png(const char* path, const tvPanel* panels, int npanels, int width, int height,
                tvError* err);

#endif
