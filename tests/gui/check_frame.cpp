// Checks a headless caisson-gui frame on its pixels: the panels are where the layout puts them, the slice
// shows the colour map (and the boundaries in their colours), the colour bar is the colour map, the plots
// have their lines, and the text panels are not empty. Options:
//   --grains-min N    at least N pixels of the slice image in the grain colour map (the grains drawn), and the
//                     grains' colour bar is that map
//   --grains-max N    at most N such pixels (grains switched off, or a scene without grains)
//   --wall-tip-z-m Z  the wall outline (white) is drawn with its tip at height Z (m) within 1.5 px, the pixel row
//                     computed from the slice image's rectangle, its cell count and dx
//   --dx-m DX         the cell size, for --wall-tip-z-m
//   --no-suction      the scene has no suction patch
//   check_frame FRAME.png LAYOUT.json [options]
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <stb_image.h>
#include "gui/colormap.hpp"
#include "gui/layout.hpp"

using namespace caisson::gui;

namespace {
int failures = 0;
void check(bool ok, const std::string& what) {
  std::printf("%s %s\n", ok ? "ok  " : "FAIL", what.c_str());
  if (!ok) failures++;
}

struct Image {
  int w = 0, h = 0;
  unsigned char* p = nullptr;
  Rgb at(int x, int y) const {
    const unsigned char* q = p + (size_t(y) * w + x) * 4;
    return {q[0], q[1], q[2]};
  }
};
int dist(Rgb a, Rgb b) { return std::abs(a.r - b.r) + std::abs(a.g - b.g) + std::abs(a.b - b.b); }
bool is_bg(Rgb c) { return dist(c, kBackground) <= 3; }

Rect read_rect(const std::string& json, const std::string& key) {
  Rect r{0, 0, 0, 0};
  auto k = json.find("\"" + key + "\"");
  if (k == std::string::npos) return r;
  std::sscanf(json.c_str() + json.find('[', k), "[%f, %f, %f, %f]", &r.x0, &r.y0, &r.x1, &r.y1);
  return r;
}

// Fraction of the pixels of a rectangle (shrunk by `inset`) that are not background.
double filled(const Image& im, Rect r, int inset) {
  long n = 0, f = 0;
  for (int y = int(r.y0) + inset; y < int(r.y1) - inset; ++y)
    for (int x = int(r.x0) + inset; x < int(r.x1) - inset; ++x, ++n) f += !is_bg(im.at(x, y));
  return n ? double(f) / n : 0;
}

// Distance of a colour to a colour map (the nearest of 256 samples).
int to_map(Rgb (*map)(double), Rgb c, double* v = nullptr) {
  int best = 1 << 30;
  for (int k = 0; k < 256; ++k) {
    int d = dist(c, map(k / 255.0));
    if (d < best) best = d, v ? *v = k / 255.0 : 0;
  }
  return best;
}
int to_colormap(Rgb c, double* v = nullptr) { return to_map(colormap, c, v); }

// A colour bar: every pixel of its middle column on the map, running from the low end (bottom) to the high end.
void check_bar(const Image& im, Rect bar, Rgb (*map)(double), const std::string& name) {
  const int cx = int(0.5f * (bar.x0 + bar.x1));
  int bad = 0, rows = 0;
  double prev = -1;
  bool monotone = true;
  for (int y = int(bar.y1) - 2; y > int(bar.y0) + 1; --y, ++rows) {
    double v = 0;
    if (to_map(map, im.at(cx, y), &v) > 3) bad++;
    if (v + 1.0 / 64 < prev) monotone = false;
    prev = std::max(prev, v);
  }
  check(rows > 50 && bad == 0, "every " + name + " pixel is on its colour map (" + std::to_string(bad) + " off)");
  check(monotone && prev > 0.95, "the " + name + " runs from the low end to the high end of its map");
}

double read_number(const std::string& json, const std::string& key, int index = 0) {
  auto k = json.find("\"" + key + "\"");
  if (k == std::string::npos) return NAN;
  k = json.find(':', k) + 1;
  while (json[k] == ' ' || json[k] == '[') ++k;
  for (int i = 0; i < index; ++i) k = json.find(',', k) + 1;
  return std::atof(json.c_str() + k);
}
}  // namespace

int main(int argc, char** argv) {
  long grains_min = -1, grains_max = -1;
  double tip_z = NAN, dx = NAN;
  bool want_suction = true;
  for (int a = 3; a < argc; ++a) {
    const std::string o = argv[a];
    const bool has = a + 1 < argc;
    if (o == "--grains-min" && has) grains_min = std::atol(argv[++a]);
    else if (o == "--grains-max" && has) grains_max = std::atol(argv[++a]);
    else if (o == "--wall-tip-z-m" && has) tip_z = std::atof(argv[++a]);
    else if (o == "--dx-m" && has) dx = std::atof(argv[++a]);
    else if (o == "--no-suction") want_suction = false;
    else argc = 0;
  }
  if (argc < 3 || (std::isfinite(tip_z) && !(dx > 0))) {
    std::fprintf(stderr, "usage: check_frame FRAME.png LAYOUT.json [--grains-min N] [--grains-max N] "
                         "[--wall-tip-z-m Z --dx-m DX] [--no-suction]\n");
    return 2;
  }
  Image im;
  int comp = 0;
  im.p = stbi_load(argv[1], &im.w, &im.h, &comp, 4);
  if (!im.p) {
    std::fprintf(stderr, "check_frame: cannot read %s\n", argv[1]);
    return 2;
  }
  std::ifstream in(argv[2]);
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string json = ss.str();

  // The panels are where the layout puts them.
  const Layout want = make_layout(float(im.w), float(im.h));
  auto same = [](Rect a, Rect b) {
    return std::fabs(a.x0 - b.x0) < 1 && std::fabs(a.y0 - b.y0) < 1 && std::fabs(a.x1 - b.x1) < 1 && std::fabs(a.y1 - b.y1) < 1;
  };
  check(same(read_rect(json, "status"), want.status), "status line at the top");
  check(same(read_rect(json, "steering"), want.steering), "steering panel on the left");
  check(same(read_rect(json, "slice"), want.slice), "slice panel top right");
  check(same(read_rect(json, "plots"), want.plots), "plots panel bottom right");
  const Rect img = read_rect(json, "slice_image"), bar = read_rect(json, "colour_bar");
  auto inside = [](Rect a, Rect b) { return a.x0 >= b.x0 && a.y0 >= b.y0 && a.x1 <= b.x1 && a.y1 <= b.y1 && a.x1 > a.x0 + 20 && a.y1 > a.y0 + 20; };
  check(inside(img, want.slice), "slice image inside the slice panel, at least 20 px each way");
  check(inside(bar, want.slice) && bar.x0 > img.x1, "colour bar inside the slice panel, right of the image");

  // The slice: filled, and showing the colour map with many distinct values, the walls and the suction patch.
  check(filled(im, img, 2) > 0.98, "slice image has no background pixels");
  std::set<int> levels;
  long cmap = 0, wall = 0, suction = 0, n = 0, grain = 0;
  for (int y = int(img.y0) + 1; y < int(img.y1) - 1; ++y)
    for (int x = int(img.x0) + 1; x < int(img.x1) - 1; ++x, ++n) {
      const Rgb c = im.at(x, y);
      double v = 0;
      if (to_colormap(c, &v) <= 3) cmap++, levels.insert(int(v * 64));
      wall += dist(c, kWallColour) <= 3;
      suction += dist(c, kSuctionColour) <= 3;
      grain += to_map(grain_colormap, c) <= 3;
    }
  check(cmap > (grains_min > 0 ? 0.4 : 0.5) * n, "most of the slice is colour-mapped (" + std::to_string(cmap) + " of " + std::to_string(n) + ")");
  check(levels.size() >= 16, "the slice spans at least 16 of 64 colour-map levels (" + std::to_string(levels.size()) + ")");
  check(wall > 0.02 * n, "walls drawn in the slice (" + std::to_string(wall) + " px)");
  if (want_suction) {
    check(suction > 0 && suction < 0.05 * n, "the suction patch drawn on the top boundary (" + std::to_string(suction) + " px)");
    int top_suction = 0;
    for (int y = int(img.y0) + 1; y < int(img.y0) + 8; ++y)
      for (int x = int(img.x0); x < int(img.x1); ++x) top_suction += dist(im.at(x, y), kSuctionColour) <= 3;
    check(top_suction > 0, "the suction patch is at the top of the slice");
  }
  std::printf("grain-coloured pixels in the slice: %ld of %ld\n", grain, n);
  if (grains_min >= 0) {
    check(grain >= grains_min, "grains drawn in the slice: " + std::to_string(grain) + " px in the grain colour map (at least " +
                                   std::to_string(grains_min) + ")");
    const Rect gbar = read_rect(json, "grain_bar");
    check(inside(gbar, want.slice) && gbar.x0 > bar.x1, "the grains' colour bar right of the field's");
    check_bar(im, gbar, grain_colormap, "grain colour-bar");
  }
  if (grains_max >= 0)
    check(grain <= grains_max, "no grains in the slice: " + std::to_string(grain) + " px in the grain colour map (at most " +
                                   std::to_string(grains_max) + ")");

  // The colour bar is the colour map, low at the bottom, high at the top.
  check_bar(im, bar, colormap, "colour-bar");

  // The wall outline: white, its tip (the lowest white row in the middle column of the wall) where the wall's
  // height puts it on the slice image (one halo cell below z = 0, rows of (height / (nz + 2)) px).
  if (std::isfinite(tip_z)) {
    const Rect wr = read_rect(json, "wall");
    const double rows_px = (img.y1 - img.y0) / read_number(json, "slice_cells", 1);
    const double want_y = img.y1 - (tip_z / dx + 1) * rows_px;
    const int cx = int(0.5f * (wr.x0 + wr.x1));
    auto white = [&](int x, int y) { const Rgb c = im.at(x, y); return c.r > 230 && c.g > 230 && c.b > 230; };
    int low = -1;
    for (int y = int(img.y0) + 1; y < int(img.y1) - 1; ++y)
      if (white(cx, y)) low = y;
    long side = 0, side_n = 0;  // the two vertical edges, white over the wall's height
    for (int y = int(wr.y0) + 3; y < int(wr.y1) - 3; ++y, side_n += 2)
      side += (white(int(wr.x0), y) || white(int(wr.x0) + 1, y) || white(int(wr.x0) - 1, y)) +
              (white(int(wr.x1), y) || white(int(wr.x1) + 1, y) || white(int(wr.x1) - 1, y));
    check(side_n > 20 && side > 0.9 * side_n, "the wall's sides are outlined in white (" + std::to_string(side) + " of " +
                                                  std::to_string(side_n) + " px)");
    char buf[160];
    std::snprintf(buf, sizeof buf, "the wall's tip drawn at row %d, %.1f expected for z = %.6g m (1.5 px)", low, want_y,
                  tip_z);
    check(low >= 0 && std::fabs(low + 0.5 - want_y) <= 1.5, buf);
  }

  // Plots: filled frames with lines in them; text in the steering panel and the status line.
  check(filled(im, want.plots, 12) > 0.5, "plots panel is filled by the plot frames");
  long line = 0;
  for (int y = int(want.plots.y0) + 30; y < int(want.plots.y1) - 4; ++y)
    for (int x = int(want.plots.x0) + 8; x < int(want.plots.x1) - 8; ++x) {
      const Rgb c = im.at(x, y);
      line += c.r > 120 && std::abs(c.r - c.g) < 8 && std::abs(c.r - c.b) < 8;  // the grey plot lines (and text)
    }
  check(line > 400, "plot lines drawn (" + std::to_string(line) + " grey px)");
  check(filled(im, want.steering, 6) > 0.05, "steering panel has its widgets");
  check(filled(im, want.status, 4) > 0.02, "status line has text");

  stbi_image_free(im.p);
  std::printf("%s\n", failures ? "frame check FAILED" : "frame check passed");
  return failures ? 1 : 0;
}
