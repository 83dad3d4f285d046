#pragma once
// Where the panels of caisson-gui go, as fractions of the framebuffer (the tests check pixels against this).
namespace caisson::gui {

struct Rect { float x0, y0, x1, y1; };  // pixels, origin top left

struct Layout {
  Rect status, steering, slice, plots;  // the four windows
  Rect slice_image{0, 0, 0, 0};         // where the slice texture was drawn (filled in while drawing)
  Rect colour_bar{0, 0, 0, 0};
  Rect grain_bar{0, 0, 0, 0};           // the grains' colour bar (when grains are drawn)
  Rect wall{0, 0, 0, 0};                // the [wall] outline as drawn (when the scene has one)
};

inline Layout make_layout(float w, float h) {
  const float status_h = 34, left_w = 0.28f * w, slice_h = 0.5f * (h - status_h);
  Layout l;
  l.status = {0, 0, w, status_h};
  l.steering = {0, status_h, left_w, h};
  l.slice = {left_w, status_h, w, status_h + slice_h};
  l.plots = {left_w, status_h + slice_h, w, h};
  return l;
}

}  // namespace caisson::gui
