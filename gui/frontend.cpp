#include "gui/frontend.hpp"
#include <GL/gl.h>
#include <algorithm>
#include <cfloat>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <thread>
#include <fmt/format.h>
#include <imgui.h>
#include <backends/imgui_impl_opengl3.h>
#include <stb_image_write.h>
#include "gui/colormap.hpp"

namespace caisson::gui {

namespace {
using Clock = std::chrono::steady_clock;

ImU32 col(Rgb c, int a = 255) { return IM_COL32(c.r, c.g, c.b, a); }

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return kNaN;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, size_t(p * (v.size() - 1) + 0.5))];
}

bool all_finite(const std::vector<float>& v) {
  if (v.empty()) return false;
  for (float x : v)
    if (!std::isfinite(x)) return false;
  return true;
}

enum Field { kSpeed = 0, kPressure, kSolid };

// The interface's own state; everything it knows of the solver comes from the snapshot in front.
class Frontend {
 public:
  explicit Frontend(Session& s) : s_(s) {
    s_.acquire();  // the snapshot the session published when it started
    for (GLuint* t : {&tex_, &grain_tex_}) {
      glGenTextures(1, t);
      glBindTexture(GL_TEXTURE_2D, *t);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
    }
    const Snapshot& f = s_.front();
    if (s.suction().present) set_u(std::isfinite(f.suction_target_m_s) ? f.suction_target_m_s : 0.0);
    body_[0] = f.body_acceleration.x, body_[1] = f.body_acceleration.y, body_[2] = f.body_acceleration.z;
    every_ = int(f.output_every);
    run_to_ = f.target_steps;
    std::snprintf(shot_path_, sizeof shot_path_, "%s", "caisson-gui.png");
    const std::string& v = s.options().view;
    field_ = v == "pressure" ? kPressure : v == "solid" ? kSolid : kSpeed;
    const std::string& g = s.options().grains;
    show_grains_ = g != "none";
    grain_q_ = g == "contact_force" ? kGrainContactForce : g == "speed" ? kGrainSpeed : kGrainDisplacement;
    wall_force_N_ = f.wall.force_N;
  }
  ~Frontend() {
    glDeleteTextures(1, &tex_);
    glDeleteTextures(1, &grain_tex_);
  }

  void draw(int w, int h, double frame_ms) {
    const bool fresh = s_.acquire();
    const Snapshot& f = s_.front();
    if (fresh || field_ != uploaded_field_) upload_slice(f);
    layout_ = make_layout(float(w), float(h));
    frame_ms_ = frame_ms;
    draw_status(f);
    draw_steering(f);
    draw_slice(f);
    draw_plots(f);
  }
  const Layout& layout() const { return layout_; }
  const std::vector<std::string>& plotted() const { return plotted_; }  // the plots of the last frame
  size_t grains_drawn() const { return grains_drawn_; }                  // grain circles of the last frame
  // A screenshot the user asked for (button): the path, once, after the frame that asked.
  bool take_screenshot_request(std::string& path) {
    if (!shot_requested_) return false;
    shot_requested_ = false;
    path = shot_path_;
    return true;
  }

 private:
  void window(const char* name, const Rect& r, ImGuiWindowFlags extra = 0) {
    ImGui::SetNextWindowPos(ImVec2(r.x0, r.y0), ImGuiCond_Always);
    ImGui::SetNextWindowSize(ImVec2(r.x1 - r.x0, r.y1 - r.y0), ImGuiCond_Always);
    ImGui::Begin(name, nullptr, ImGuiWindowFlags_NoMove | ImGuiWindowFlags_NoResize | ImGuiWindowFlags_NoCollapse |
                                    ImGuiWindowFlags_NoSavedSettings | extra);
  }

  void set_u(double u) { u_mm_s_ = u * 1e3, q_l_min_ = s_.suction().q_l_min(u); }

  void draw_status(const Snapshot& f) {
    window("status", layout_.status, ImGuiWindowFlags_NoTitleBar | ImGuiWindowFlags_NoScrollbar);
    const char* state = !f.error.empty() ? "ERROR" : f.finished ? "finished" : f.paused ? "paused" : "running";
    ImGui::Text("%s | step %lld / %lld | t = %.4f s | %.2f MLUPS | %s (%s) %s | frame %.1f ms | %s", state, f.step,
                f.target_steps, f.time_s, f.mlups, f.backend.c_str(), f.precision.c_str(), f.device.c_str(),
                frame_ms_, s_.scene().name.c_str());
    if (f.piping) {
      ImGui::SameLine();
      ImGui::TextColored(ImVec4(1, 0.55f, 0.1f, 1), "| PIPING detected (onset t = %.4g s)", f.piping_onset_s);
    }
    if (f.yield_ms > 0.05) {
      ImGui::SameLine();
      ImGui::Text("| solver yields %.1f ms/step for the frame rate", f.yield_ms);
    }
    if (!f.error.empty()) {
      ImGui::SameLine();
      ImGui::TextColored(ImVec4(1, 0.3f, 0.3f, 1), "%s", f.error.c_str());
    }
    ImGui::End();
  }

  void draw_steering(const Snapshot& f) {
    window("Steering", layout_.steering);
    const SuctionInfo& su = s_.suction();
    if (su.present) {
      ImGui::TextUnformatted("Suction (inside the bucket)");
      ImGui::Text("target   u = %.4g mm/s  =  Q %.4g L/min", f.suction_target_m_s * 1e3, su.q_l_min(f.suction_target_m_s));
      ImGui::Text("applied  u = %.4g mm/s  (scene ramp: %.0f %%)", f.suction_m_s * 1e3,
                  f.suction_target_m_s != 0 ? 100.0 * f.suction_m_s / f.suction_target_m_s : 100.0);
      ImGui::Text("measured outflow %.4g L/min (Q equiv. %.4g)", f.outflow_m3_s * 60000.0,
                  su.q_l_min(f.outflow_m3_s / su.area_m2));
      ImGui::Text("alpha %.3g, A_bucket %.4g m^2", su.alpha, su.bucket_area_m2);
      if (ImGui::InputDouble("u [mm/s]", &u_mm_s_, 0.1, 1.0, "%.4f")) q_l_min_ = su.q_l_min(u_mm_s_ * 1e-3), by_q_ = false;
      if (ImGui::InputDouble("Q [L/min]", &q_l_min_, 0.1, 1.0, "%.4f")) u_mm_s_ = su.u_m_s(q_l_min_) * 1e3, by_q_ = true;
      ImGui::Checkbox("ramp over", &ramp_);
      ImGui::SameLine();
      ImGui::SetNextItemWidth(80);
      ImGui::InputDouble("s##ramp", &ramp_s_, 0, 0, "%.3g");
      if (ImGui::Button("Apply suction")) {
        if (ramp_) {
          const long long n = std::max(1LL, (long long)std::llround(ramp_s_ / f.dt_s));
          s_.ramp("suction.velocity_m_s", f.suction_target_m_s, u_mm_s_ * 1e-3, n);
        } else if (by_q_) {
          s_.request("suction.flow_rate_l_min", q_l_min_);
        } else {
          s_.request("suction.velocity_m_s", u_mm_s_ * 1e-3);
        }
      }
      ImGui::Separator();
    }
    if (f.wall.present) {
      const WallState& wl = f.wall;
      ImGui::Text("Wall (%s): tip z = %.4g mm", wl.free ? "free along z" : "fixed", wl.lo.z * 1e3);
      ImGui::Text("v = %.4g mm/s (up +)", wl.velocity_m_s * 1e3);
      ImGui::Text("force of the fluid %.4g N, grains %.4g N", wl.fluid_force_N, wl.grain_force_N);
      if (wl.free) {  // F_segment, steerable (wall.force_N)
        ImGui::Text("applied force %.4g N (down)", wl.force_N);
        ImGui::InputDouble("F [N]##wall", &wall_force_N_, 0.01, 0.1, "%.4g");
        if (ImGui::Button("Apply wall force")) s_.request("wall.force_N", wall_force_N_);
      }
      ImGui::Separator();
    }
    ImGui::TextUnformatted("Run");
    if (ImGui::Button(f.paused ? "Resume" : "Pause")) f.paused ? s_.resume() : s_.pause();
    ImGui::SameLine();
    if (ImGui::Button("Single step")) s_.pause(), s_.step_once();
    ImGui::SetNextItemWidth(120);
    ImGui::InputScalar("##runto", ImGuiDataType_S64, &run_to_);
    ImGui::SameLine();
    if (ImGui::Button("Run to step")) s_.set_target_steps(run_to_);
    ImGui::SetNextItemWidth(120);
    ImGui::InputInt("##every", &every_);
    ImGui::SameLine();
    if (ImGui::Button("Output every")) s_.request("output.every_steps", double(std::max(1, every_)));
    ImGui::InputDouble("g_x [m/s^2]", &body_[0], 0, 0, "%.4g");
    ImGui::InputDouble("g_y [m/s^2]", &body_[1], 0, 0, "%.4g");
    ImGui::InputDouble("g_z [m/s^2]", &body_[2], 0, 0, "%.4g");
    if (ImGui::Button("Apply body acceleration")) {
      const double cur[3] = {f.body_acceleration.x, f.body_acceleration.y, f.body_acceleration.z};
      for (int a = 0; a < 3; ++a)
        if (body_[a] != cur[a]) s_.request(fmt::format("fluid.body_acceleration_m_s2.{}", char('x' + a)), body_[a]);
    }
    ImGui::Separator();
    ImGui::TextUnformatted("Slice (x-z plane)");
    ImGui::RadioButton("speed", &field_, kSpeed);
    ImGui::SameLine();
    ImGui::RadioButton("pressure", &field_, kPressure);
    ImGui::SameLine();
    ImGui::RadioButton("solid", &field_, kSolid);
    if (f.grains.total > 0) {
      ImGui::Checkbox("grains by", &show_grains_);
      ImGui::SameLine();
      ImGui::RadioButton("displ.", &grain_q_, kGrainDisplacement);
      ImGui::SameLine();
      ImGui::RadioButton("contact F", &grain_q_, kGrainContactForce);
      ImGui::SameLine();
      ImGui::RadioButton("speed##grains", &grain_q_, kGrainSpeed);
    }
    int y = f.slice.y;
    const int ny = s_.scene().lattice.ny;
    if (ny > 1 && ImGui::SliderInt("y cell", &y, 0, ny - 1)) s_.set_slice_y(y);
    ImGui::Separator();
    ImGui::InputText("##shot", shot_path_, sizeof shot_path_);
    ImGui::SameLine();
    if (ImGui::Button("Screenshot")) shot_requested_ = true;
    ImGui::Separator();
    ImGui::Text("Steering log (%zu changes)", f.changes.size());
    for (size_t i = f.changes.size() > 8 ? f.changes.size() - 8 : 0; i < f.changes.size(); ++i)
      ImGui::Text("%lld  %s = %.6g", f.changes[i].step, f.changes[i].key.c_str(), f.changes[i].value);
    const LatencyStats lat = s_.latency();
    if (!lat.apply_ms.empty())
      ImGui::Text("latency to apply: last %.2f ms, max %.2f ms", lat.apply_ms.back(),
                  *std::max_element(lat.apply_ms.begin(), lat.apply_ms.end()));
    ImGui::End();
  }

  void upload_slice(const Snapshot& f) {
    const Slice& sl = f.slice;
    if (sl.w == 0) return;
    const std::vector<float>& v = field_ == kSpeed ? sl.speed_m_s : field_ == kPressure ? sl.pressure_Pa : sl.solid;
    lo_ = FLT_MAX, hi_ = -FLT_MAX;
    for (size_t k = 0; k < v.size(); ++k)
      if (sl.kind[k] == kFluidCell || field_ == kSolid) lo_ = std::min(lo_, v[k]), hi_ = std::max(hi_, v[k]);
    if (field_ == kSolid) lo_ = 0, hi_ = 1;
    if (lo_ > hi_) lo_ = 0, hi_ = 1;  // no fluid cell in the slice
    if (!(hi_ > lo_)) hi_ = lo_ + std::max(1e-12f, std::fabs(lo_) * 1e-6f);  // a uniform field
    rgba_.resize(v.size() * 4);
    for (size_t k = 0; k < v.size(); ++k) {
      Rgb c;
      switch (field_ == kSolid ? int(kFluidCell) : int(sl.kind[k])) {
        case kFluidCell: c = colormap((v[k] - lo_) / (hi_ - lo_)); break;
        case kWallCell: c = kWallColour; break;
        case kSuctionCell: c = kSuctionColour; break;
        case kVelocityCell: c = kVelocityColour; break;
        case kPressureCell: c = kPressureColour; break;
        default: c = {40, 40, 40};
      }
      rgba_[4 * k] = c.r, rgba_[4 * k + 1] = c.g, rgba_[4 * k + 2] = c.b, rgba_[4 * k + 3] = 255;
    }
    glBindTexture(GL_TEXTURE_2D, tex_);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA, sl.w, sl.h, 0, GL_RGBA, GL_UNSIGNED_BYTE, rgba_.data());
    tex_w_ = sl.w, tex_h_ = sl.h;
    uploaded_field_ = field_;
  }

  // x (or z) in metres -> pixels of the slice image (the halo ring is one cell on each side; z points up)
  struct SliceMap {
    ImVec2 p, size;
    float scale;
    double dx;
    float x(double x_m) const { return p.x + float((x_m / dx + 1) * scale); }
    float z(double z_m) const { return p.y + size.y - float((z_m / dx + 1) * scale); }
    float len(double l_m) const { return float(l_m / dx * scale); }
  };

  void draw_slice(const Snapshot& f) {
    static const char* names[] = {"flow speed [m/s]", "pressure [Pa]", "solid fraction"};
    static const char* grain_names[] = {"accumulated displacement [m]", "contact-force sum [N]", "speed [m/s]"};
    window("Slice", layout_.slice);
    ImGui::Text("%s at y cell %d (x-z plane, halo ring = boundaries: grey walls, cyan suction, magenta pressure)",
                names[field_], f.slice.y);
    const bool grains = show_grains_ && f.grains.total > 0;
    grains_drawn_ = 0;
    if (f.grains.total > 0)
      ImGui::Text("grains cut by the plane y = %.4g mm: %zu of %zu%s%s", f.grains.plane_y_m * 1e3, f.grains.size(),
                  f.grains.total, grains ? ", coloured by " : " (hidden)", grains ? grain_names[grain_q_] : "");
    if (tex_w_ > 0) {
      const ImVec2 avail = ImGui::GetContentRegionAvail();
      const float bar_w = grains ? 190 : 90;
      const float scale = std::min((avail.x - bar_w - 20) / tex_w_, avail.y / tex_h_);
      const ImVec2 size(tex_w_ * scale, tex_h_ * scale);
      const ImVec2 p = ImGui::GetCursorScreenPos();
      // rows bottom (z = -1) first in the texture: flip so that z points up
      ImGui::Image((ImTextureID)(intptr_t)tex_, size, ImVec2(0, 1), ImVec2(1, 0));
      layout_.slice_image = {p.x, p.y, p.x + size.x, p.y + size.y};
      ImDrawList* dl = ImGui::GetWindowDrawList();
      const LatticeScene& L = s_.scene().lattice;
      const SliceMap m{p, size, scale, L.dx_m};
      dl->PushClipRect(p, ImVec2(p.x + size.x, p.y + size.y), true);
      if (grains) draw_grains(dl, m, f);
      // the obstacles, and the bucket wall where it is now (a free wall moves), outlined
      const double top = L.nz * L.dx_m;
      for (auto& ob : s_.scene().obstacles)
        dl->AddRect(ImVec2(m.x(ob.min_m.x), m.z(std::min(ob.max_m.z, top))), ImVec2(m.x(ob.max_m.x), m.z(ob.min_m.z)),
                    col(kWallOutline), 0, 0, 2);
      layout_.wall = {0, 0, 0, 0};
      if (f.wall.present) {
        const Rect r{m.x(f.wall.lo.x), m.z(std::min(f.wall.hi.z, top)), m.x(f.wall.hi.x), m.z(f.wall.lo.z)};
        dl->AddRect(ImVec2(r.x0, r.y0), ImVec2(r.x1, r.y1), col(kWallOutline), 0, 0, 2);
        layout_.wall = r;
      }
      dl->PopClipRect();
      // colour bars with their ranges: the field's, and the grains' to its right
      const float bx = p.x + size.x + 12, by0 = p.y + 14, by1 = p.y + size.y - 14, bw = 22;
      layout_.colour_bar = colour_bar(dl, bx, by0, by1, bw, lo_, hi_, colormap);
      layout_.grain_bar = {0, 0, 0, 0};
      if (grains) layout_.grain_bar = colour_bar(dl, bx + 95, by0, by1, bw, glo_, ghi_, grain_colormap);
    }
    ImGui::End();
  }

  Rect colour_bar(ImDrawList* dl, float bx, float by0, float by1, float bw, float lo, float hi, Rgb (*map)(double)) {
    const int nseg = 64;
    for (int k = 0; k < nseg; ++k) {
      const float a = by1 - (by1 - by0) * (k + 1) / nseg, b = by1 - (by1 - by0) * k / nseg;
      dl->AddRectFilled(ImVec2(bx, std::floor(a)), ImVec2(bx + bw, std::ceil(b)), col(map((k + 0.5) / nseg)));
    }
    dl->AddText(ImVec2(bx, by0 - 14), IM_COL32_WHITE, fmt::format("{:.3g}", hi).c_str());
    dl->AddText(ImVec2(bx, by1 + 1), IM_COL32_WHITE, fmt::format("{:.3g}", lo).c_str());
    return {bx, by0, bx + bw, by1};
  }

  // Each grain the plane cuts: a disc of its intersection radius at its x, z, in the grain colour map over the
  // range of the grains shown (their colour bar), with a dark rim once it is more than 3 px across. The discs are
  // rasterised here into an overlay texture of the slice image's size in pixels (one texel a pixel, edges
  // anti-aliased by coverage), rebuilt when the snapshot, the quantity or the size changes, and drawn as one
  // quad of the draw list: a thousand discs as draw-list polygons cost llvmpipe about 100 ms a frame.
  void draw_grains(ImDrawList* dl, const SliceMap& m, const Snapshot& f) {
    const GrainSlice& g = f.grains;
    const int W = int(std::ceil(m.size.x)), H = int(std::ceil(m.size.y));
    if (W <= 0 || H <= 0) return;
    if (f.serial != grain_serial_ || grain_q_ != grain_q_drawn_ || W != gtex_w_ || H != gtex_h_) {
      const std::vector<float>& v = g.value[grain_q_];
      glo_ = FLT_MAX, ghi_ = -FLT_MAX;
      for (float x : v)
        if (std::isfinite(x)) glo_ = std::min(glo_, x), ghi_ = std::max(ghi_, x);
      if (glo_ > ghi_) glo_ = 0, ghi_ = 1;
      if (!(ghi_ > glo_)) ghi_ = glo_ + std::max(1e-12f, std::fabs(glo_) * 1e-6f);  // all the same (at the start)
      grgba_.assign(size_t(W) * H * 4, 0);
      for (size_t i = 0; i < g.size(); ++i) {
        const float cx = m.x(g.x_m[i]) - m.p.x, cy = m.z(g.z_m[i]) - m.p.y, r = m.len(g.r_m[i]);
        const Rgb c = grain_colormap((v[i] - glo_) / (ghi_ - glo_));
        const bool rim = r > 3;
        const int x0 = std::max(0, int(std::floor(cx - r - 1))), x1 = std::min(W - 1, int(std::ceil(cx + r + 1)));
        const int y0 = std::max(0, int(std::floor(cy - r - 1))), y1 = std::min(H - 1, int(std::ceil(cy + r + 1)));
        for (int y = y0; y <= y1; ++y)
          for (int x = x0; x <= x1; ++x) {
            const float dx = x + 0.5f - cx, dy = y + 0.5f - cy, d = std::sqrt(dx * dx + dy * dy);
            const float a = std::clamp(r - d + 0.5f, 0.f, 1.f);
            unsigned char* q = &grgba_[(size_t(y) * W + x) * 4];
            const auto alpha = (unsigned char)std::lround(255 * a);
            if (alpha == 0 || alpha < q[3]) continue;  // (a neighbour's disc already covers it more)
            const Rgb u = rim && d > r - 1.5f ? kGrainOutline : c;
            q[0] = u.r, q[1] = u.g, q[2] = u.b, q[3] = alpha;
          }
      }
      glBindTexture(GL_TEXTURE_2D, grain_tex_);
      glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
      glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA, W, H, 0, GL_RGBA, GL_UNSIGNED_BYTE, grgba_.data());
      grain_serial_ = f.serial, grain_q_drawn_ = grain_q_, gtex_w_ = W, gtex_h_ = H;
    }
    dl->AddImage((ImTextureID)(intptr_t)grain_tex_, m.p, ImVec2(m.p.x + W, m.p.y + H));
    grains_drawn_ = g.size();
  }

  // One plot of a monitor against simulated time, with the steering changes marked (orange: suction, light blue:
  // the wall's force). Decimated to about two points per pixel column.
  void plot(const char* name, const std::vector<float>& v, const Snapshot& f, float h) {
    const auto& t = f.series.t_s;
    if (!all_finite(v) || t.size() != v.size()) return;
    plotted_.push_back(name);
    ImGui::InvisibleButton(fmt::format("##{}", name).c_str(), ImVec2(ImGui::GetContentRegionAvail().x, h));
    const ImVec2 a = ImGui::GetItemRectMin(), b = ImGui::GetItemRectMax();
    ImDrawList* dl = ImGui::GetWindowDrawList();
    dl->AddRectFilled(a, b, ImGui::GetColorU32(ImGuiCol_FrameBg));
    float lo = *std::min_element(v.begin(), v.end()), hi = *std::max_element(v.begin(), v.end());
    if (!(hi > lo)) {
      const float d = std::max(1e-12f, 0.5f * std::fabs(lo));
      lo -= d, hi += d;
    }
    const double t0 = t.front(), t1 = std::max(double(t.back()), t0 + f.dt_s);
    const float pad = 3;
    auto X = [&](double tt) { return a.x + pad + (b.x - a.x - 2 * pad) * float((tt - t0) / (t1 - t0)); };
    auto Y = [&](float y) { return b.y - pad - (b.y - a.y - 2 * pad) * (y - lo) / (hi - lo); };
    for (auto& c : f.changes) {
      const bool suction = c.key.rfind("suction.", 0) == 0, wall = c.key == "wall.force_N";
      if (!suction && !wall) continue;
      const double tc = double(c.step) * f.dt_s;
      if (tc < t0 || tc > t1) continue;
      dl->AddLine(ImVec2(X(tc), a.y), ImVec2(X(tc), b.y), col(suction ? kMarkerColour : kWallForceMarkerColour), 1.5f);
    }
    const size_t n = v.size(), stride = std::max<size_t>(1, n / size_t(std::max(1.f, 2 * (b.x - a.x))));
    pts_.clear();
    for (size_t i = 0; i < n; i += stride) pts_.push_back(ImVec2(X(t[i]), Y(v[i])));
    if ((n - 1) % stride) pts_.push_back(ImVec2(X(t[n - 1]), Y(v[n - 1])));
    if (pts_.size() >= 2) dl->AddPolyline(pts_.data(), int(pts_.size()), ImGui::GetColorU32(ImGuiCol_PlotLines), 0, 1.f);
    dl->AddText(ImVec2(a.x + 6, a.y + 2), IM_COL32_WHITE, fmt::format("{} = {:.4g}", name, v.back()).c_str());
    const std::string range = fmt::format("{:.3g} .. {:.3g}", lo, hi);
    dl->AddText(ImVec2(b.x - 8 - ImGui::CalcTextSize(range.c_str()).x, a.y + 2), IM_COL32(170, 170, 170, 255),
                range.c_str());
    if (ImGui::IsItemHovered()) {  // the sample under the mouse
      const double tm = t0 + (ImGui::GetIO().MousePos.x - a.x - pad) / (b.x - a.x - 2 * pad) * (t1 - t0);
      const size_t i = std::min<size_t>(n - 1, std::lower_bound(t.begin(), t.end(), float(tm)) - t.begin());
      ImGui::SetTooltip("t = %.5g s: %s = %.6g", t[i], name, v[i]);
    }
  }

  void draw_plots(const Snapshot& f) {
    window("Monitors", layout_.plots);
    const Series& s = f.series;
    ImGui::Text("monitors against time, %zu samples to t = %.4g s (orange: suction changes%s)", s.t_s.size(),
                s.t_s.empty() ? 0.0 : s.t_s.back(), f.wall.free ? ", light blue: wall force changes" : "");
    struct P { const char* name; const std::vector<float>* v; };
    std::vector<P> ps;
    for (P p : {P{"dP [Pa]", &s.dP_Pa}, P{"embedment [m]", &s.embedment_m}, P{"mean contact force [N]", &s.contact_N},
                P{"mean particle speed [m/s]", &s.particle_speed_m_s}})
      if (all_finite(*p.v)) ps.push_back(p);
    if (ps.empty()) ps = {P{"kinetic energy [J]", &s.kinetic_J}, P{"max velocity [m/s]", &s.max_velocity_m_s}};
    if (f.wall.free) ps.push_back(P{"wall velocity [m/s]", &s.wall_velocity_m_s});
    if (s_.suction().present) {
      ps.push_back(P{"outflow measured [L/min]", &s.outflow_l_min});
      ps.push_back(P{"suction applied [m/s]", &s.suction_m_s});
    }
    const float h = std::max(30.f, (ImGui::GetContentRegionAvail().y - 4.f * ps.size()) / float(ps.size()) - 2.f);
    plotted_.clear();
    for (auto& p : ps) plot(p.name, *p.v, f, h);
    ImGui::End();
  }

  Session& s_;
  Layout layout_{};
  GLuint tex_ = 0, grain_tex_ = 0;
  long long grain_serial_ = -1;
  int grain_q_drawn_ = -1, gtex_w_ = 0, gtex_h_ = 0;
  std::vector<unsigned char> grgba_;
  int tex_w_ = 0, tex_h_ = 0, field_ = kSpeed, uploaded_field_ = -1, every_ = 1;
  float lo_ = 0, hi_ = 1, glo_ = 0, ghi_ = 1;
  std::vector<unsigned char> rgba_;
  std::vector<ImVec2> pts_;
  std::vector<std::string> plotted_;
  size_t grains_drawn_ = 0;
  int grain_q_ = kGrainDisplacement;
  double u_mm_s_ = 0, q_l_min_ = 0, ramp_s_ = 0.5, body_[3] = {0, 0, 0}, frame_ms_ = 0, wall_force_N_ = 0;
  bool by_q_ = false, ramp_ = false, shot_requested_ = false, show_grains_ = true;
  long long run_to_ = 0;
  char shot_path_[512];
};

void write_layout(const std::string& path, const Frontend& fe, const Snapshot& f, int w, int h) {
  const Layout& l = fe.layout();
  auto r = [](const Rect& x) { return fmt::format("[{:.1f}, {:.1f}, {:.1f}, {:.1f}]", x.x0, x.y0, x.x1, x.y1); };
  std::string plots;
  for (auto& p : fe.plotted()) plots += fmt::format("{}\"{}\"", plots.empty() ? "" : ", ", p);
  std::ofstream o(path);
  o << fmt::format(
      "{{\"width\": {}, \"height\": {}, \"status\": {}, \"steering\": {}, \"slice\": {}, \"plots\": {}, "
      "\"slice_image\": {}, \"colour_bar\": {}, \"grain_bar\": {}, \"wall\": {}, \"slice_cells\": [{}, {}], "
      "\"grains_drawn\": {}, \"grains_cut\": {}, \"grains_total\": {}, \"wall_lo_z_m\": {:.9g}, "
      "\"plots_drawn\": [{}]}}\n",
      w, h, r(l.status), r(l.steering), r(l.slice), r(l.plots), r(l.slice_image), r(l.colour_bar), r(l.grain_bar),
      r(l.wall), f.slice.w, f.slice.h, fe.grains_drawn(), f.grains.size(), f.grains.total,
      f.wall.present ? f.wall.lo.z : 0.0, plots);
}
}  // namespace

void apply_style() {
  ImGui::StyleColorsDark();
  ImGuiStyle& st = ImGui::GetStyle();
  const ImVec4 bg(kBackground.r / 255.f, kBackground.g / 255.f, kBackground.b / 255.f, 1.f);
  st.Colors[ImGuiCol_WindowBg] = bg;
  st.Colors[ImGuiCol_ChildBg] = bg;
  st.WindowRounding = 0;
}

bool write_screenshot(const std::string& path, int w, int h) {
  std::vector<unsigned char> px(size_t(w) * h * 4), flipped(px.size());
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, w, h, GL_RGBA, GL_UNSIGNED_BYTE, px.data());
  for (int y = 0; y < h; ++y)  // GL rows are bottom-up
    std::memcpy(&flipped[size_t(h - 1 - y) * w * 4], &px[size_t(y) * w * 4], size_t(w) * 4);
  for (size_t k = 3; k < flipped.size(); k += 4) flipped[k] = 255;
  return stbi_write_png(path.c_str(), w, h, 4, flipped.data(), w * 4) != 0;
}

int run_frontend(Session& session, Platform& platform) {
  const Options& opt = session.options();
  Frontend fe(session);
  const auto started = Clock::now();
  // Headless latency probe: the run is held short of its end, one step per request not yet made, so that every
  // probe is applied before the end however slow the interface is next to the solver (on a loaded machine a short
  // run could end first); each request releases one step, and the run still ends at its step count.
  const long long end_step = session.target_steps();
  const int n_probe = platform.interactive() ? 0 : std::max(0, opt.probe_latency);
  auto hold = [&](int made) {
    if (n_probe > 0) session.set_target_steps(std::max(0LL, end_step - (n_probe - made)));
  };
  hold(0);
  session.start();
  std::vector<double> frame_ms, frame_ms_running, frame_ms_idle, interval_ms, build_ms;
  long long seen_serial = -1;
  auto last = Clock::now();
  int frames_done = 0, probes = 0;
  long long probe_serial = -1;
  double last_frame_ms = 0;
  // Frame-rate guard: when the frame interval grows past 30 ms (the solver taking the interface's CPU), the
  // solver thread is asked to sleep a little after each step; when frames are quick again, less.
  double interval_ema = 0, yield = 0;
  const bool guard = session.options().fps_guard || (platform.interactive() && session.options().backend == "cpu");
  bool shot_ok = true;
  for (;;) {
    const auto t0 = Clock::now();
    platform.new_frame();
    ImGui_ImplOpenGL3_NewFrame();
    ImGui::NewFrame();
    int w = 0, h = 0;
    platform.framebuffer_size(w, h);
    fe.draw(w, h, last_frame_ms);
    ImGui::Render();
    glViewport(0, 0, w, h);
    glClearColor(kBackground.r / 255.f, kBackground.g / 255.f, kBackground.b / 255.f, 1.f);
    glClear(GL_COLOR_BUFFER_BIT);
    ImGui_ImplOpenGL3_RenderDrawData(ImGui::GetDrawData());
    glFinish();
    const Snapshot& f = session.front();
    const auto t1 = Clock::now();
    if (f.serial != seen_serial) build_ms.push_back(f.build_ms), seen_serial = f.serial;
    last_frame_ms = std::chrono::duration<double, std::milli>(t1 - t0).count();
    frame_ms.push_back(last_frame_ms);
    const double interval = std::chrono::duration<double, std::milli>(t0 - last).count();
    if (frame_ms.size() > 3) {  // the first frames build fonts and shaders
      interval_ms.push_back(interval);
      (!f.finished && !f.paused ? frame_ms_running : frame_ms_idle).push_back(last_frame_ms);
    }
    last = t0;
    interval_ema = interval_ema == 0 ? interval : 0.8 * interval_ema + 0.2 * interval;
    if (guard && !f.finished && !f.paused) {
      if (interval_ema > 30.0) yield = std::min(50.0, yield * 1.1 + 0.2);
      else if (interval_ema < 24.0) yield = std::max(0.0, yield * 0.9 - 0.02);
      session.set_yield_ms(yield);
    }

    std::string shot;
    if (fe.take_screenshot_request(shot)) {
      const bool ok = write_screenshot(shot, w, h);
      fmt::print("screenshot {}: {}\n", shot, ok ? "written" : "FAILED");
    }
    // Headless: the interface itself makes the probe requests, one a frame at most, each once the last one has
    // been applied and shown in a snapshot, as a person at a slider would.
    if (probes < n_probe && f.step < end_step && f.serial > probe_serial && f.error.empty() &&
        session.latency().publish_ms.size() >= size_t(probes)) {
      session.request("output.every_steps", double(f.output_every));
      probes++;
      probe_serial = f.serial;
      hold(probes);
    }
    const bool at_end = f.finished && (platform.interactive() || f.step >= end_step);  // not a probe's hold
    frames_done = at_end ? frames_done + 1 : 0;
    const bool stuck = !platform.interactive() && !f.error.empty() && f.paused;  // the watchdog stopped it
    const bool done_headless =
        !platform.interactive() && ((at_end && frames_done >= 3 && int(frame_ms.size()) >= opt.min_frames) || stuck);
    const bool done_scripted = platform.interactive() && !opt.screenshot.empty() && f.finished && frames_done >= 3;
    if (done_headless || done_scripted) {
      if (!opt.screenshot.empty()) {
        shot_ok = write_screenshot(opt.screenshot, w, h);
        fmt::print("screenshot {}: {}\n", opt.screenshot, shot_ok ? "written" : "FAILED");
      }
      if (!opt.layout.empty()) write_layout(opt.layout, fe, f, w, h);
      platform.present();
      break;
    }
    platform.present();
    if (platform.should_close()) break;
    if (!platform.interactive() && opt.fps > 0) {  // the frame cap (a window follows vsync instead)
      const auto next = t0 + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / opt.fps));
      std::this_thread::sleep_until(next);
    }
  }
  const std::string dir = session.finish();
  const LatencyStats lat = session.latency();
  const Snapshot& f = session.front();
  const double wall = std::chrono::duration<double>(Clock::now() - started).count();
  const double cells = double(session.scene().lattice.nx) * session.scene().lattice.ny * session.scene().lattice.nz;
  fmt::print("run directory: {}  ({} steps, {} steering changes; {:.2f} s, {:.2f} MLUPS overall)\n", dir, f.step,
             f.changes.size(), wall, cells * f.step / wall / 1e6);
  auto mean = [](const std::vector<double>& v) {
    double s = 0;
    for (double x : v) s += x;
    return v.empty() ? kNaN : s / v.size();
  };
  fmt::print("frames: {}; frame time with the solver running: mean {:.2f} ms, p95 {:.2f} ms, max {:.2f} ms "
             "({} frames); frame interval mean {:.2f} ms ({:.1f} fps)\n",
             frame_ms.size(), mean(frame_ms_running), percentile(frame_ms_running, 0.95),
             percentile(frame_ms_running, 1.0), frame_ms_running.size(), mean(interval_ms),
             1000.0 / mean(interval_ms));
  if (!build_ms.empty())
    fmt::print("snapshots: {} shown, built on the solver thread in mean {:.3f} ms, max {:.3f} ms (slice {}x{}, "
               "{} of {} grains cut by its plane)\n",
               build_ms.size(), mean(build_ms), percentile(build_ms, 1.0), f.slice.w, f.slice.h, f.grains.size(),
               f.grains.total);
  if (frame_ms_idle.size() > 10)
    fmt::print("frame time with the solver idle: mean {:.2f} ms, p95 {:.2f} ms ({} frames)\n", mean(frame_ms_idle),
               percentile(frame_ms_idle, 0.95), frame_ms_idle.size());
  if (!lat.apply_ms.empty())
    fmt::print("steering latency ({} requests): to the applying step boundary median {:.3f} ms, max {:.3f} ms; "
               "to the first snapshot showing it median {:.3f} ms, max {:.3f} ms\n",
               lat.apply_ms.size(), percentile(lat.apply_ms, 0.5), percentile(lat.apply_ms, 1.0),
               percentile(lat.publish_ms, 0.5), percentile(lat.publish_ms, 1.0));
  if (opt.probe_latency > 0 && int(lat.apply_ms.size()) != opt.probe_latency) {
    fmt::print(stderr, "caisson-gui: {} of {} probe requests were applied\n", lat.apply_ms.size(), opt.probe_latency);
    return 1;
  }
  if (!f.error.empty()) {
    fmt::print(stderr, "caisson-gui: {}\n", f.error);
    return f.error_code ? f.error_code : 1;
  }
  return shot_ok ? 0 : 1;
}

}  // namespace caisson::gui
