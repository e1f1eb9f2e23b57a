/* tools_plot.h: line plots written as PNG files (PLplot stays inside tools_plot.c). */
#ifndef TV_TOOLS_PLOT_H
#define TV_TOOLS_PLOT_H

#include "tv_base.h"

typedef struct tvPlotSeries {
  const double* x;
  const double* y;
  int n;
  const char* label; /* legend entry, or NULL */
  int color;         /* 1 black, 2 blue, 3 red, 4 green, 5 orange */
} tvPlotSeries;

typedef struct tvPlotPanel {
  const char* title;
  const char* xlabel;
  const char* ylabel;
  const tvPlotSeries* series;
  int nseries;
} tvPlotPanel;

/* Panels stacked top to bottom in one PNG of width x height pixels, written to a temporary
 * file and renamed onto path. Returns 0, or a negative code when no PNG driver is available
 * or the file cannot be written. */
int tv_plot_png(const char* path, int width, int height, const tvPlotPanel* panels, int npanels,
                tvError* err);

#endif
