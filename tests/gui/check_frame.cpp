// Checks a headless caisson-gui frame on its pixels: the panels are where the layout puts them, the slice
// shows the colour map (and the boundaries in their colours), the colour bar is the colour map, the plots
// have their lines, and the text panels are not empty.
//   check_frame FRAME.png LAYOUT.json
#include <cmath>
#include <cstdio>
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

// Distance of a colour to the colour map (the nearest of 256 samples).
int to_colormap(Rgb c, double* v = nullptr) {
  int best = 1 << 30;
  for (int k = 0; k < 256; ++k) {
    int d = dist(c, colormap(k / 255.0));
    if (d < best) best = d, v ? *v = k / 255.0 : 0;
  }
  return best;
}
}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: check_frame FRAME.png LAYOUT.json\n");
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
  long cmap = 0, wall = 0, suction = 0, n = 0;
  for (int y = int(img.y0) + 1; y < int(img.y1) - 1; ++y)
    for (int x = int(img.x0) + 1; x < int(img.x1) - 1; ++x, ++n) {
      const Rgb c = im.at(x, y);
      double v = 0;
      if (to_colormap(c, &v) <= 3) cmap++, levels.insert(int(v * 64));
      wall += dist(c, kWallColour) <= 3;
      suction += dist(c, kSuctionColour) <= 3;
    }
  check(cmap > 0.5 * n, "most of the slice is colour-mapped (" + std::to_string(cmap) + " of " + std::to_string(n) + ")");
  check(levels.size() >= 16, "the slice spans at least 16 of 64 colour-map levels (" + std::to_string(levels.size()) + ")");
  check(wall > 0.02 * n, "walls drawn in the slice (" + std::to_string(wall) + " px)");
  check(suction > 0 && suction < 0.05 * n, "the suction patch drawn on the top boundary (" + std::to_string(suction) + " px)");
  int top_suction = 0;
  for (int y = int(img.y0) + 1; y < int(img.y0) + 8; ++y)
    for (int x = int(img.x0); x < int(img.x1); ++x) top_suction += dist(im.at(x, y), kSuctionColour) <= 3;
  check(top_suction > 0, "the suction patch is at the top of the slice");

  // The colour bar is the colour map, low at the bottom, high at the top.
  const int cx = int(0.5f * (bar.x0 + bar.x1));
  int bad = 0, rows = 0;
  double prev = -1;
  bool monotone = true;
  for (int y = int(bar.y1) - 2; y > int(bar.y0) + 1; --y, ++rows) {
    double v = 0;
    if (to_colormap(im.at(cx, y), &v) > 3) bad++;
    if (v + 1.0 / 64 < prev) monotone = false;
    prev = std::max(prev, v);
  }
  check(rows > 50 && bad == 0, "every colour-bar pixel is on the colour map (" + std::to_string(bad) + " off)");
  check(monotone && prev > 0.95, "the colour bar runs from the low end to the high end of the map");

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
